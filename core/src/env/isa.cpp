// ISA layers (US Standard Atmosphere 1976 Table 4): piecewise-linear
// temperature in geopotential altitude, hydrostatic pressure.
#include <algorithm>
#include <cmath>

#include "vtvl/atmosphere.hpp"

namespace vtvl {

namespace {

struct Layer {
  double base_m;          // geopotential altitude of the layer base H_b [m']
  double lapse_K_m;       // dT/dH in the layer L_b [K/m']
  double base_T_K;        // T_b [K]
  double base_p_Pa;       // p_b [Pa], from the layers below (tabulated values)
};

// US Standard Atmosphere 1976 Table 4 (p_b as tabulated there).
constexpr Layer kLayers[] = {
    {0.0, -0.0065, 288.15, 101325.0},     // troposphere
    {11000.0, 0.0, 216.65, 22632.06},     // tropopause
    {20000.0, 0.0010, 216.65, 5474.889},  // stratosphere 1
    {32000.0, 0.0028, 228.65, 868.0187},  // stratosphere 2
    {47000.0, 0.0, 270.65, 110.9063},     // stratopause
    {51000.0, -0.0028, 270.65, 66.93887}, // mesosphere 1
    {71000.0, -0.0020, 214.65, 3.956420}, // mesosphere 2
};

}  // namespace

double geopotential_altitude_m(double h) { return isa::kEarthRadius_m * h / (isa::kEarthRadius_m + h); }

IsaState isa_at_geopotential(double H_in) {
  const double H = std::clamp(H_in, isa::kMinGeopotentialAltitude_m, isa::kMaxGeopotentialAltitude_m);
  int i = 0;
  for (int k = 1; k < static_cast<int>(sizeof kLayers / sizeof kLayers[0]); ++k)
    if (H >= kLayers[k].base_m) i = k;
  const Layer& l = kLayers[i];
  const double g0_R = isa::kStandardGravity_m_s2 / isa::kGasConstant_J_kgK;
  const double dH = H - l.base_m;
  IsaState s;
  s.geopotential_altitude_m = H;
  s.temperature_K = l.base_T_K + l.lapse_K_m * dH;
  // Hydrostatic equation with the ideal gas law (USSA76 eq. 33a / 33b).
  if (l.lapse_K_m == 0.0)
    s.pressure_Pa = l.base_p_Pa * std::exp(-g0_R * dH / l.base_T_K);
  else
    s.pressure_Pa = l.base_p_Pa * std::pow(l.base_T_K / s.temperature_K, g0_R / l.lapse_K_m);
  s.density_kg_m3 = s.pressure_Pa / (isa::kGasConstant_J_kgK * s.temperature_K);
  s.speed_of_sound_m_s = std::sqrt(isa::kRatioOfSpecificHeats * isa::kGasConstant_J_kgK * s.temperature_K);
  return s;
}

IsaState isa_at_geometric(double h) { return isa_at_geopotential(geopotential_altitude_m(h)); }

double isa_density_kg_m3(double h) { return isa_at_geometric(h).density_kg_m3; }

}  // namespace vtvl
