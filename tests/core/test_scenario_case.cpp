// Scenario-case resolution (vtvl/scenario_case.hpp) against the shipped
// scenario file's cases as the file states them, and the closed loop's own
// rule: with the NMPC's prediction backlash the backlash inverse is off.
#include <gtest/gtest.h>

#include "test_support.hpp"
#include "vtvl/closed_loop.hpp"
#include "vtvl/controller.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/scenario_case.hpp"

namespace {

using namespace vtvl;

TEST(ScenarioCase, ShippedCasesResolveAsTheFileSays) {
  const ScenarioParams s = load_scenario_file(vtvl_test::paper_file("scenario.json"));
  const ControllerParams c = load_controller_file(vtvl_test::paper_file("controller.json"));
  ASSERT_TRUE(c.compensation.gimbal_backlash_inverse);

  const ScenarioCaseEffects I = resolve_scenario_case(s, "I");
  EXPECT_EQ(I.plant, "ideal");
  EXPECT_EQ(I.controller, "nmpc");
  EXPECT_TRUE(I.controller_file.empty());
  ASSERT_TRUE(I.ekf_process_model_includes.has_value());
  EXPECT_TRUE(I.ekf_process_model_includes->empty());
  EXPECT_FALSE(I.backlash_inverse_allowed);  // no play in the EKF: no inverse of it
  const ControllerParams cI = controller_for_case(c, I);
  EXPECT_TRUE(cI.ekf.process_model_includes.empty());
  EXPECT_FALSE(cI.compensation.gimbal_backlash_inverse);

  const ScenarioCaseEffects II = resolve_scenario_case(s, "II");
  EXPECT_EQ(II.plant, "mismatch");
  EXPECT_FALSE(II.ekf_process_model_includes.has_value());
  EXPECT_TRUE(II.backlash_inverse_allowed);
  const ControllerParams cII = controller_for_case(c, II);
  EXPECT_EQ(cII.ekf.process_model_includes, c.ekf.process_model_includes);
  EXPECT_TRUE(cII.compensation.gimbal_backlash_inverse);

  const ScenarioCaseEffects naive = resolve_scenario_case(s, "II-naive");
  EXPECT_TRUE(naive.nmpc_prediction_backlash);
  EXPECT_FALSE(naive.backlash_inverse_allowed);
  EXPECT_EQ(controller_for_case(c, naive).ekf.process_model_includes, c.ekf.process_model_includes);

  EXPECT_EQ(resolve_scenario_case(s, "III").controller_file, "../tuned/paper-weights.controller.json");
  EXPECT_EQ(resolve_scenario_case(s, "III-ft").controller_file, "../tuned/paper-weights.flight-test.controller.json");
  EXPECT_EQ(resolve_scenario_case(s, "IV-ft").controller_file, "../tuned/paper-weights.flight-test.controller.json");
  EXPECT_EQ(resolve_scenario_case(s, "pid").controller, "pid");

  ClosedLoopConfig cfg;
  configure_for_case(cfg, vtvl_test::paper_vehicle(), naive);
  EXPECT_TRUE(cfg.nmpc_prediction_backlash);
  EXPECT_EQ(cfg.plant.name, "mismatch");
}

TEST(ScenarioCase, UnknownLabelNamesTheLabelsThereAre) {
  const ScenarioParams s = load_scenario_file(vtvl_test::paper_file("scenario.json"));
  try {
    resolve_scenario_case(s, "V", "scen.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key_path(), "scenarios");
    EXPECT_NE(std::string(e.what()).find("no scenario named 'V' (have I, II, II-naive, III, III-ft, IV, IV-ft, pid)"),
              std::string::npos) << e.what();
  }
}

TEST(ScenarioCase, ClosedLoopSwitchesTheInverseOffWhenTheNmpcModelsThePlay) {
  const ControllerParams c = load_controller_file(vtvl_test::paper_file("controller.json"));
  ClosedLoopConfig cfg;
  EXPECT_TRUE(controller_for_config(c, cfg).compensation.gimbal_backlash_inverse);
  cfg.nmpc_prediction_backlash = true;
  EXPECT_FALSE(controller_for_config(c, cfg).compensation.gimbal_backlash_inverse);
}

}  // namespace
