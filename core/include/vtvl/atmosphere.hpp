// The International Standard Atmosphere (ISO 2533:1975 / ICAO Doc 7488, equal
// to the US Standard Atmosphere 1976 below 86 km): temperature, pressure,
// density and speed of sound versus altitude.
#pragma once

namespace vtvl {

namespace isa {
constexpr double kSeaLevelTemperature_K = 288.15;      // T0 [K]
constexpr double kSeaLevelPressure_Pa = 101325.0;      // p0 [Pa]
constexpr double kSeaLevelDensity_kg_m3 = 1.225;       // rho0 [kg/m^3]
constexpr double kGasConstant_J_kgK = 287.05287;       // R of dry air [J/(kg K)]
constexpr double kRatioOfSpecificHeats = 1.4;          // gamma [-]
constexpr double kStandardGravity_m_s2 = 9.80665;      // g0, defines geopotential metres [m/s^2]
constexpr double kEarthRadius_m = 6356766.0;           // r0 for geometric <-> geopotential [m]
constexpr double kMinGeopotentialAltitude_m = -5000.0; // the troposphere is extended down to here [m]
constexpr double kMaxGeopotentialAltitude_m = 84852.0; // top of the table (86 km geometric) [m]
}  // namespace isa

// The atmosphere at one altitude.
struct IsaState {
  double geopotential_altitude_m = 0;  // H [m']
  double temperature_K = 0;            // T [K]
  double pressure_Pa = 0;              // p [Pa]
  double density_kg_m3 = 0;            // rho = p / (R T) [kg/m^3]
  double speed_of_sound_m_s = 0;       // sqrt(gamma R T) [m/s]
};

// Geopotential altitude H = r0 h / (r0 + h) of a geometric altitude h [m].
double geopotential_altitude_m(double geometric_altitude_m);

// The ISA at a geopotential altitude; clamped to the table's range
// [-5 km, 84.852 km].
IsaState isa_at_geopotential(double geopotential_altitude_m);

// The ISA at a geometric altitude above mean sea level [m].
IsaState isa_at_geometric(double geometric_altitude_m);

// Density alone, at a geometric altitude [kg/m^3].
double isa_density_kg_m3(double geometric_altitude_m);

}  // namespace vtvl
