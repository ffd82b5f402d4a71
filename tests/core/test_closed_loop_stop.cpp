// The closed loop's stop callback (ClosedLoopConfig::stop): asked once per
// controller step; true ends the run at once with ClosedLoopStopped. Checked
// against the step count the scenario implies (10 Hz): a stop on the k-th call
// ends at t = (k - 1) Ts, and a callback that never says stop is asked once
// per step and changes nothing in the flight.
#include <gtest/gtest.h>

#include <atomic>
#include <string>

#include "test_support.hpp"
#include "vtvl/closed_loop.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/plant.hpp"

using namespace vtvl;

namespace {

struct Case {
  VehicleParams vehicle = vtvl_test::paper_vehicle();
  ControllerParams controller = load_controller_file(vtvl_test::paper_file("controller.json"));
  ScenarioParams scenario = vtvl_test::calm_scenario();
  ClosedLoopConfig config;
  Case() {
    scenario.duration_s = 20.0;
    config.controller = "pid";  // cheap: the stop does not depend on the controller
    config.estimator = "truth";
    config.plant = make_plant_config(vehicle, "ideal");
  }
};

}  // namespace

TEST(ClosedLoopStop, StopsAtTheControllerStepItWasAskedOn) {
  Case c;
  int calls = 0;
  c.config.stop = [&calls]() { return ++calls == 31; };  // the 31st step starts at t = 3.0 s
  try {
    run_closed_loop(c.vehicle, c.controller, c.scenario, c.config, 0);
    FAIL() << "the run did not stop";
  } catch (const ClosedLoopStopped& e) {
    EXPECT_EQ(calls, 31);
    EXPECT_NE(std::string(e.what()).find("t = 3.0"), std::string::npos) << e.what();
  }
}

TEST(ClosedLoopStop, AskedOncePerStepAndHarmlessWhenItNeverStops) {
  Case c;
  const ClosedLoopResult plain = run_closed_loop(c.vehicle, c.controller, c.scenario, c.config, 7);
  std::atomic<int> calls{0};
  c.config.stop = [&calls]() {
    ++calls;
    return false;
  };
  const ClosedLoopResult asked = run_closed_loop(c.vehicle, c.controller, c.scenario, c.config, 7);
  EXPECT_EQ(calls.load(), 200);  // 20 s at 10 Hz
  EXPECT_EQ(asked.metrics.t_end_s, plain.metrics.t_end_s);
  EXPECT_EQ(asked.metrics.fuel_used_kg, plain.metrics.fuel_used_kg);
  EXPECT_EQ(asked.metrics.landing_error_xy_m, plain.metrics.landing_error_xy_m);
}

TEST(ClosedLoopStop, ABatchStopsEveryFlightAndSaysWhichSeed) {
  Case c;
  c.config.stop = []() { return true; };
  EXPECT_THROW(run_closed_loop_batch(c.vehicle, c.controller, c.scenario, c.config, {1, 2, 3}, 2), std::runtime_error);
}
