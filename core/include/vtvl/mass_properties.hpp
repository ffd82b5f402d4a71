// Mass properties from components: structure (parallel-axis shifted) + each
// engine as a point mass at its mount + each fuel tank as a point mass.
#pragma once
#include <vector>

#include "vtvl/vehicle.hpp"

namespace vtvl {

struct MassProperties {
  double mass_kg = 0;                     // total mass [kg]
  Vec3 cg_body_m = Vec3::Zero();          // CG in body axes [m]
  Mat3 inertia_kgm2 = Mat3::Identity();   // inertia about the CG, body axes [kg m^2]
};

// Fuel mass in each tank when `fuel_kg` remains, following the drain rule.
std::vector<double> tank_fuel_kg(const VehicleParams& v, double fuel_kg);

// Mass, CG and inertia about the CG with `fuel_kg` of fuel on board.
MassProperties mass_properties(const VehicleParams& v, double fuel_kg);
// Same with the engine mounts already resolved; allocates nothing.
MassProperties mass_properties(const VehicleParams& v, const std::vector<EngineMount>& mounts, double fuel_kg);

// Mass properties without fuel (structure + engines).
MassProperties dry_mass_properties(const VehicleParams& v);

// Checks the component model against the file's measured dry totals (when
// present and the listed mounts are in force); throws InputError otherwise.
void check_dry_totals(const VehicleParams& v, const std::string& file_label, double tol = 1e-6);

}  // namespace vtvl
