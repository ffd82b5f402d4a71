// ISA layers (US Standard Atmosphere 1976 Table 4): piecewise-linear
// temperature in geopotential altitude, hydrostatic pressure.
#include <algorithm>
#include <cmath>

#include "vtvl/atmosphere.hpp"

namespace vtvl {

namespace {

struct Layer {
  double base_m;     // geopotential altitude of the layer base H_b [m']
  double lapse_K_m;  // dT/dH in the layer L_b [K/m']
};

// US Standard Atmosphere 1976 Table 4: the bases and lapse rates define it all.
constexpr Layer kLayers[] = {
    {0.0, -0.0065},     // troposphere
    {11000.0, 0.0},     // tropopause
    {20000.0, 0.0010},  // stratosphere 1
    {32000.0, 0.0028},  // stratosphere 2
    {47000.0, 0.0},     // stratopause
    {51000.0, -0.0028}, // mesosphere 1
    {71000.0, -0.0020}, // mesosphere 2
};
constexpr int kNumLayers = static_cast<int>(sizeof kLayers / sizeof kLayers[0]);

// Temperature and pressure H - H_b above the base (T_b, p_b) of a layer with
// lapse L (hydrostatic equation with the ideal gas law, USSA76 eq. 33a / 33b).
void in_layer(double lapse, double Tb, double pb, double dH, double& T, double& p) {
  const double g0_R = isa::kStandardGravity_m_s2 / isa::kGasConstant_J_kgK;
  T = Tb + lapse * dH;
  p = lapse == 0.0 ? pb * std::exp(-g0_R * dH / Tb) : pb * std::pow(Tb / T, g0_R / lapse);
}

// Base temperatures and pressures, integrated up from sea level rather than
// taken from the rounded table so that p(H) is continuous at the bases.
struct Bases {
  double T_K[kNumLayers];   // T_b [K]
  double p_Pa[kNumLayers];  // p_b [Pa]
};
const Bases& bases() {
  static const Bases b = [] {
    Bases r{};
    r.T_K[0] = isa::kSeaLevelTemperature_K;
    r.p_Pa[0] = isa::kSeaLevelPressure_Pa;
    for (int k = 1; k < kNumLayers; ++k)
      in_layer(kLayers[k - 1].lapse_K_m, r.T_K[k - 1], r.p_Pa[k - 1], kLayers[k].base_m - kLayers[k - 1].base_m,
               r.T_K[k], r.p_Pa[k]);
    return r;
  }();
  return b;
}

}  // namespace

double geopotential_altitude_m(double h) { return isa::kEarthRadius_m * h / (isa::kEarthRadius_m + h); }

IsaState isa_at_geopotential(double H_in) {
  const double H = std::clamp(H_in, isa::kMinGeopotentialAltitude_m, isa::kMaxGeopotentialAltitude_m);
  int i = 0;
  for (int k = 1; k < kNumLayers; ++k)
    if (H >= kLayers[k].base_m) i = k;
  const Bases& b = bases();
  IsaState s;
  s.geopotential_altitude_m = H;
  in_layer(kLayers[i].lapse_K_m, b.T_K[i], b.p_Pa[i], H - kLayers[i].base_m, s.temperature_K, s.pressure_Pa);
  s.density_kg_m3 = s.pressure_Pa / (isa::kGasConstant_J_kgK * s.temperature_K);
  s.speed_of_sound_m_s = std::sqrt(isa::kRatioOfSpecificHeats * isa::kGasConstant_J_kgK * s.temperature_K);
  return s;
}

IsaState isa_at_geometric(double h) { return isa_at_geopotential(geopotential_altitude_m(h)); }

double isa_density_kg_m3(double h) { return isa_at_geometric(h).density_kg_m3; }

}  // namespace vtvl
