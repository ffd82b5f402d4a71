// Binding of software in the loop's plant (core/sil/plant_link.hpp): one
// flight of the plant against a flight-software process over LCM, with the
// GIL released; the result as simulate_closed_loop gives it, plus the link's
// timing, or the abort when the flight software was lost.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>

#include "bindings.hpp"
#include "sil/plant_link.hpp"
#include "vtvl/closed_loop.hpp"
#include "vtvl/errors.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace vtvl_py {

using namespace vtvl;

void bind_sil(nb::module_& m) {
  m.def(
      "fly_sil_plant",
      [](const std::string& vehicle_json, const std::string& controller_json, const std::string& scenario_json,
         const std::string& scenario_case, std::uint64_t seed, double compute_delay_s, const nb::dict& plant_options,
         const std::string& lcm_url, bool lockstep, double command_timeout_s, double startup_timeout_s,
         const std::string& meta_json) {
        const VehicleParams v = parse_vehicle_json(vehicle_json, "<vehicle>");
        ControllerParams c = parse_controller_json(controller_json, "<controller>");
        const ScenarioParams s = parse_scenario_json(scenario_json, "<scenario>");
        bool draw_cg = true;
        read_option(plant_options, "draw_cg_offset", draw_cg);
        const ClosedLoopConfig cfg = closed_loop_config(v, c, s, "", "", "ekf", "", compute_delay_s, false, draw_cg,
                                                        plant_options, scenario_case);
        if (cfg.controller != "nmpc")
          throw InputError("", "scenario_case", "software in the loop flies the NMPC (the C API's), not " + cfg.controller);
        if (cfg.nmpc_prediction_backlash || cfg.gimbal_excitation_rad.squaredNorm() > 0)
          throw InputError("", "scenario_case",
                           "software in the loop flies the C API's flight software: no NMPC prediction backlash, no "
                           "gimbal excitation");
        if (!(command_timeout_s > 0)) throw InputError("", "command_timeout_s", "must be > 0");
        sil::PlantLinkOptions o;
        o.lcm_url = lcm_url;
        o.lockstep = lockstep;
        o.flight_test = (cfg.landing_mode.empty() ? s.landing.mode : cfg.landing_mode) == "flight_test";
        o.control_period_s = 1.0 / s.simulation.controller_rate_hz;
        o.n_control_steps = static_cast<int>(std::llround(s.duration_s / o.control_period_s));
        o.compute_delay_s = compute_delay_s;
        o.command_timeout_s = command_timeout_s;
        o.startup_timeout_s = startup_timeout_s;
        o.meta_json = meta_json;
        ClosedLoopResult r;
        std::string lost;
        double lost_t = 0;
        sil::LinkTiming timing;
        {
          nb::gil_scoped_release release;
          const std::unique_ptr<sil::PlantLink> link = sil::make_plant_link(o);
          try {
            r = run_closed_loop_linked(v, s, cfg, seed, *link);
          } catch (const sil::FlightSoftwareLost& e) {
            lost = e.what();
            lost_t = e.t_s;
          }
          link->finish();
          timing = link->timing();
        }
        nb::dict d;
        if (!lost.empty()) {
          d["seed"] = seed;
          d["aborted"] = true;
          d["reason"] = lost;
          d["t_s"] = lost_t;
        } else {
          d = closed_loop_result_dict(r, seed, cfg.keep_sensors);
          d["aborted"] = false;
        }
        nb::dict t;
        t["mode"] = lockstep ? "lockstep" : "realtime";
        t["command_latency_s"] = timing.command_latency_s;
        t["control_instants"] = timing.control_instants;
        t["deadline_misses"] = timing.deadline_misses;
        t["max_behind_s"] = timing.max_behind_s;
        d["timing"] = t;
        return d;
      },
      "vehicle_json"_a, "controller_json"_a, "scenario_json"_a, "scenario_case"_a, "seed"_a = 0,
      "compute_delay_s"_a = 0.01, "plant_options"_a = nb::dict(), "lcm_url"_a = "udpm://239.255.76.67:7667?ttl=0",
      "lockstep"_a = true, "command_timeout_s"_a = 2.0, "startup_timeout_s"_a = 60.0, "meta_json"_a = "",
      "One flight of the plant of `scenario_case` against the flight-software process on `lcm_url` (vtvl fsw): "
      "the sensors published, the commands applied. Lock-step: deterministic, the in-process flight bit for bit. "
      "Real time: paced by the wall clock; 'timing' has the command latencies and deadline misses. No command "
      "within command_timeout_s: {'aborted': True, 'reason', 't_s'}");
}

}  // namespace vtvl_py
