// Mass properties from components (vehicle file `provenance.derived`):
// structure shifted by the parallel-axis theorem, engines and fuel tanks as
// point masses.
#include "vtvl/mass_properties.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "vtvl/errors.hpp"

namespace vtvl {

namespace {

// Inertia of a point mass m at offset r about the reference point.
Mat3 point_inertia(double m, const Vec3& r) { return m * (r.squaredNorm() * Mat3::Identity() - r * r.transpose()); }

struct Accumulator {
  double m = 0;
  Vec3 first_moment = Vec3::Zero();
  void add(double mass, const Vec3& at) {
    m += mass;
    first_moment += mass * at;
  }
};

}  // namespace

std::vector<double> tank_fuel_kg(const VehicleParams& v, double fuel_kg) {
  std::vector<double> out(v.tanks.size(), 0.0);
  fuel_kg = std::max(0.0, fuel_kg);
  if (v.fuel_drain == FuelDrain::proportional) {
    for (size_t i = 0; i < v.tanks.size(); ++i) out[i] = fuel_kg * v.tanks[i].fraction;
    return out;
  }
  // Sequential: the first listed tank empties first; the tanks start at their
  // initial shares and the fuel burnt is taken from the front.
  double burnt = std::max(0.0, v.fuel_initial_kg - fuel_kg);
  for (size_t i = 0; i < v.tanks.size(); ++i) {
    const double initial = v.fuel_initial_kg * v.tanks[i].fraction;
    const double take = std::min(initial, burnt);
    out[i] = initial - take;
    burnt -= take;
  }
  return out;
}

namespace {
// Fuel in tank i without allocating (the drain rule of tank_fuel_kg).
double fuel_in_tank(const VehicleParams& v, size_t i, double fuel_kg) {
  fuel_kg = std::max(0.0, fuel_kg);
  if (v.fuel_drain == FuelDrain::proportional) return fuel_kg * v.tanks[i].fraction;
  double burnt = std::max(0.0, v.fuel_initial_kg - fuel_kg);
  for (size_t k = 0; k < i; ++k) burnt -= std::min(v.fuel_initial_kg * v.tanks[k].fraction, burnt);
  const double initial = v.fuel_initial_kg * v.tanks[i].fraction;
  return initial - std::min(initial, burnt);
}
}  // namespace

MassProperties mass_properties(const VehicleParams& v, double fuel_kg) {
  return mass_properties(v, engine_mounts(v), fuel_kg);
}

MassProperties mass_properties(const VehicleParams& v, const std::vector<EngineMount>& mounts, double fuel_kg) {
  // Allocation-free: the NMPC and the plant call this inside their steps.
  struct TankFuel {
    const VehicleParams& v;
    double fuel_kg;
    double operator[](size_t i) const { return fuel_in_tank(v, i, fuel_kg); }
  } fuel{v, fuel_kg};

  Accumulator acc;
  acc.add(v.structure_mass_kg, v.structure_cg_body_m);
  for (const auto& e : mounts) acc.add(v.engine_mass_each_kg, e.position_body_m);
  for (size_t i = 0; i < v.tanks.size(); ++i) acc.add(fuel[i], v.tanks[i].position_body_m);

  MassProperties mp;
  mp.mass_kg = acc.m;
  mp.cg_body_m = acc.first_moment / acc.m;
  const Vec3& cg = mp.cg_body_m;
  Mat3 J = v.structure_inertia_kgm2 + point_inertia(v.structure_mass_kg, v.structure_cg_body_m - cg);
  for (const auto& e : mounts) J += point_inertia(v.engine_mass_each_kg, e.position_body_m - cg);
  for (size_t i = 0; i < v.tanks.size(); ++i) J += point_inertia(fuel[i], v.tanks[i].position_body_m - cg);
  mp.inertia_kgm2 = 0.5 * (J + J.transpose());
  return mp;
}

MassProperties dry_mass_properties(const VehicleParams& v) {
  VehicleParams empty = v;
  empty.fuel_initial_kg = 0;
  return mass_properties(empty, 0.0);
}

void check_dry_totals(const VehicleParams& v, const std::string& file_label, double tol) {
  // The measured totals describe the listed engines; other counts are designs.
  if (!v.dry || static_cast<int>(v.mounts.size()) != v.engine_count) return;
  const MassProperties mp = dry_mass_properties(v);
  const DryTotals& d = *v.dry;
  auto report = [&](const std::string& key, const std::string& what, double model, double file) {
    std::ostringstream s;
    s.precision(9);
    s << "structure + engines give " << what << " " << model << ", the measured total is " << file
      << " (tolerance " << tol << ")";
    throw InputError(file_label, key, s.str());
  };
  if (std::abs(mp.mass_kg - d.mass_kg) > tol) report("mass.dry_kg", "mass", mp.mass_kg, d.mass_kg);
  for (int i = 0; i < 3; ++i)
    if (std::abs(mp.cg_body_m(i) - d.cg_body_m(i)) > tol)
      report("mass.cg_dry_body_m[" + std::to_string(i) + "]", "CG", mp.cg_body_m(i), d.cg_body_m(i));
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      const double want = i == k ? d.inertia_diag_kgm2(i) : 0.0;
      if (std::abs(mp.inertia_kgm2(i, k) - want) > tol)
        report("mass.inertia_dry_kgm2[" + std::to_string(i) + "]",
               "inertia element (" + std::to_string(i) + "," + std::to_string(k) + ")", mp.inertia_kgm2(i, k), want);
    }
}

}  // namespace vtvl
