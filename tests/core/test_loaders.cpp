// The strict loaders: the shipped files load; bad input names its key path.
#include <gtest/gtest.h>

#include "test_support.hpp"
#include <functional>
#include "vtvl/controller.hpp"
#include "vtvl/pid_ff.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/nmpc.hpp"
#include "vtvl/scenario.hpp"
#include "io/json_reader.hpp"

using namespace vtvl;
using vtvl_test::edited_vehicle;
using vtvl_test::paper_file;

TEST(Loaders, ShippedFilesLoad) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  EXPECT_EQ(v.engine_count, 2);
  EXPECT_NEAR(v.command_limits_rad(1), deg2rad(15), 1e-15);
  const ControllerParams c = load_controller_file(paper_file("controller.json"));
  EXPECT_EQ(c.nmpc.prediction_horizon, 8);
  EXPECT_EQ(c.nmpc.control_horizon_blocks, (std::vector<int>{4, 2}));
  EXPECT_NEAR(c.nmpc.gimbal_rate_abs_max_rad_s(0), deg2rad(30), 1e-15);
  ASSERT_TRUE(c.pid_gains.has_value());  // the tuned baseline gains are stored in the file
  EXPECT_EQ(c.pid_gains->attitude_kp, default_pid_gains().attitude_kp);
  EXPECT_EQ(c.pid_gains->position_kd, default_pid_gains().position_kd);
  EXPECT_TRUE(c.compensation.gimbal_backlash_inverse);
  EXPECT_NEAR(c.compensation.dead_zone_rad, deg2rad(0.05), 1e-15);
  const ScenarioParams s = load_scenario_file(paper_file("scenario.json"));
  EXPECT_EQ(s.reference.waypoints.size(), 5u);
  EXPECT_GE(s.cases.size(), 4u);
  EXPECT_EQ(s.cases.at("pid").controller, "pid");
  EXPECT_EQ(s.cases.at("II").plant, "mismatch");
}

TEST(Loaders, ReferenceInterpolatesTable3) {
  const ScenarioParams s = load_scenario_file(paper_file("scenario.json"));
  EXPECT_LT((s.reference.position(0.5) - Vec3(0, -0.5, -1.5)).norm(), 1e-12);
  EXPECT_LT((s.reference.position(10.5) - Vec3(0, -0.5, -3)).norm(), 1e-12);
  EXPECT_LT((s.reference.position(30) - Vec3(0, 0, -3)).norm(), 1e-12);
  EXPECT_LT((s.reference.position(45) - Vec3(0, 0, -1.5)).norm(), 1e-12);  // -3 (50 - t)/10
  EXPECT_LT((s.reference.position(58) - Vec3(0, 0, 0)).norm(), 1e-12);
}

namespace {
std::string key_path_of(const std::function<void(nlohmann::json&)>& edit) {
  try {
    edited_vehicle(edit);
  } catch (const InputError& e) {
    return e.key_path();
  }
  return "<accepted>";
}
}  // namespace

TEST(Loaders, VehicleErrorsNameTheKeyPath) {
  EXPECT_EQ(key_path_of([](auto& j) { j["mass"]["structure"]["colour"] = "red"; }), "mass.structure.colour");
  EXPECT_EQ(key_path_of([](auto& j) { j["engines"].erase("thrust_max_each_N"); }), "engines.thrust_max_each_N");
  EXPECT_EQ(key_path_of([](auto& j) { j["mass"]["structure"]["mass_kg"] = -1.0; }), "mass.structure.mass_kg");
  EXPECT_EQ(key_path_of([](auto& j) { j["gimbal"]["servo"]["pitch_y"]["damping_ratio"] = 0.0; }),
            "gimbal.servo.pitch_y.damping_ratio");
  EXPECT_EQ(key_path_of([](auto& j) { j["engines"]["mounts"][1]["position_body_m"] = {0.01, 0.0}; }),
            "engines.mounts[1].position_body_m");
  EXPECT_EQ(key_path_of([](auto& j) { j["fuel"]["tanks"][0]["fraction"] = 0.5; }), "fuel.tanks");
  EXPECT_EQ(key_path_of([](auto& j) { j["schema"] = "vtvl.vehicle/2"; }), "schema");
  EXPECT_EQ(key_path_of([](auto& j) { j["sensors"]["imu_rate_hz"] = "fast"; }), "sensors.imu_rate_hz");
  EXPECT_EQ(key_path_of([](auto& j) { j["effects"] = {{"thrust_scale", {{"factor", 0.9}}}}; }),
            "effects.thrust_scale.scale");
  EXPECT_EQ(key_path_of([](auto& j) { j["effects"] = {{"magic", {{"x", 1}}}}; }), "effects.magic");
}

TEST(Loaders, NonJsonTextIsRefusedWithFileName) {
  try {
    parse_vehicle_json("{\"schema\": NaN}", "bad.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
  }
  EXPECT_THROW(load_vehicle_file("/nonexistent/vehicle.json"), InputError);
}

TEST(Loaders, EffectsOverrideObjectParses) {
  const VehicleParams v = edited_vehicle([](auto& j) {
    j["effects"] = {{"gimbal_backlash", {{"half_width_rad", {0.017, 0.035, 0.035}}}},
                    {"thrust_scale", {{"scale", 0.93}}}};
  });
  ASSERT_TRUE(v.effects.gimbal_backlash_half_width_rad.has_value());
  EXPECT_NEAR((*v.effects.gimbal_backlash_half_width_rad)(1), 0.035, 1e-15);
  EXPECT_NEAR(*v.effects.thrust_scale, 0.93, 1e-15);
  EXPECT_FALSE(v.effects.throttle_delay_s.has_value());
}

TEST(Loaders, BacklashInverseNeedsTheEkfsBacklash) {
  std::string text = io::read_text_file(paper_file("controller.json"));
  const std::string key = "\"gimbal_backlash\",";
  const size_t at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  text.erase(at, key.size());  // the EKF no longer models the play the inverse needs
  try {
    parse_controller_json(text, "c.json");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("actuator_compensation.gimbal_backlash_inverse"), std::string::npos) << e.what();
  }
}

TEST(Loaders, ControllerQpFormulationIsOptional) {
  const nlohmann::json paper = vtvl_test::read_json(paper_file("controller.json"));
  EXPECT_EQ(parse_controller_json(paper.dump()).nmpc.qp_formulation, "condensed");  // absent: the default
  for (const char* f : {"condensed", "sparse"}) {
    nlohmann::json j = paper;
    j["nmpc"]["solver"]["qp_formulation"] = f;
    const ControllerParams c = parse_controller_json(j.dump());
    EXPECT_EQ(c.nmpc.qp_formulation, f);
    EXPECT_EQ(std::string(to_string(nmpc_settings(c.nmpc).qp_formulation)), f);
  }
  nlohmann::json j = paper;
  j["nmpc"]["solver"]["qp_formulation"] = "dense";
  try {
    parse_controller_json(j.dump());
    FAIL() << "qp_formulation \"dense\" accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key_path(), "nmpc.solver.qp_formulation");
  }
}

TEST(Loaders, LandingHardwareLoadsAndBadValuesNameTheKeyPath) {
  const VehicleParams v = vtvl_test::paper_vehicle();
  ASSERT_EQ(v.landing_gear.feet_body_m.size(), 4u);
  EXPECT_NEAR(v.landing_gear.feet_body_m[0].tail<2>().norm(), 0.3, 1e-6);
  EXPECT_GT(v.landing_gear.stiffness_N_m, 0);
  EXPECT_NEAR(v.motor_travel_limits_rad(1), deg2rad(17), 1e-12);  // command limit + play (assumed)
  EXPECT_GT(v.idle_throttle, 0);
  EXPECT_GT(v.sensors.altimeter_range_max_m, v.sensors.altimeter_range_min_m);
  struct Case {
    std::function<void(nlohmann::json&)> edit;
    const char* path;
  };
  const std::vector<Case> cases = {
      {[](auto& j) { j["gimbal"]["motor"]["travel_limits_deg"] = {2.0, 17.0, 17.0}; }, "gimbal.motor.travel_limits_deg"},
      {[](auto& j) { j["landing_gear"]["feet_body_m"] = {{0, 0.1, 0.1}, {0, -0.1, 0.1}}; }, "landing_gear.feet_body_m"},
      {[](auto& j) { j["landing_gear"]["feet_body_m"][2] = {0, "x", 0.1}; }, "landing_gear.feet_body_m[2][1]"},
      {[](auto& j) { j["landing_gear"]["stiffness_N_m_each"] = -5; }, "landing_gear.stiffness_N_m_each"},
      {[](auto& j) { j["landing_gear"].erase("friction_coefficient"); }, "landing_gear.friction_coefficient"},
      {[](auto& j) { j["sensors"]["altimeter"]["range_max_m"] = 0.01; }, "sensors.altimeter.range_max_m"},
      {[](auto& j) { j["sensors"]["leg_switches"]["debounce_s"] = -0.1; }, "sensors.leg_switches.debounce_s"},
      {[](auto& j) { j["sensors"]["leg_switches"]["colour"] = "red"; }, "sensors.leg_switches.colour"},
      {[](auto& j) { j["engines"]["idle_throttle"] = 1.0; }, "engines.idle_throttle"},
      {[](auto& j) { j["engines"]["spool_down_time_constant_s"] = 0; }, "engines.spool_down_time_constant_s"},
      {[](auto& j) { j["effects"]["servo_reaction_torque"] = {{"scale", 1.0}}; }, "effects.servo_reaction_torque.inertia_scale"},
  };
  for (const Case& c : cases) {
    try {
      edited_vehicle(c.edit);
      ADD_FAILURE() << c.path << ": accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.key_path(), c.path) << e.what();
    }
  }
}

TEST(Loaders, ScenarioLandingPadHeightAndItsDispersion) {
  const ScenarioParams s = load_scenario_file(paper_file("scenario.json"));
  EXPECT_EQ(s.landing.pad_height_m, 0.0);
  EXPECT_NEAR(s.disturbances.landing_pad_height_bound_m, 0.05, 1e-15);
  nlohmann::json j = vtvl_test::read_json(paper_file("scenario.json"));
  j["disturbances"]["landing_pad_height_bound_m"] = 2.0;
  try {
    parse_scenario_json(j.dump(), "s.json");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key_path(), "disturbances.landing_pad_height_bound_m");
  }
}
