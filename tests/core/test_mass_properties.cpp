// Mass properties from components against independent sums and Table 2.
#include <gtest/gtest.h>

#include "test_support.hpp"
#include "vtvl/errors.hpp"
#include "vtvl/mass_properties.hpp"

using namespace vtvl;
using vtvl_test::edited_vehicle;
using vtvl_test::paper_vehicle;

TEST(MassProperties, DryTotalsOfTable2) {
  const VehicleParams v = paper_vehicle();
  const MassProperties mp = dry_mass_properties(v);
  EXPECT_NEAR(mp.mass_kg, 4.138, 1e-6);
  EXPECT_NEAR(mp.cg_body_m(0), 0.40, 1e-6);
  EXPECT_NEAR(mp.inertia_kgm2(0, 0), 3.0765e-2, 1e-6);
  EXPECT_NEAR(mp.inertia_kgm2(1, 1), 5.2328e-1, 1e-6);
  EXPECT_NEAR(mp.inertia_kgm2(2, 2), 5.2328e-1, 1e-6);
  EXPECT_NEAR(mp.inertia_kgm2(1, 2), 0.0, 1e-6);
}

TEST(MassProperties, RefusesFileWhoseComponentsMissTheDryTotals) {
  try {
    edited_vehicle([](nlohmann::json& j) { j["mass"]["structure"]["mass_kg"] = 3.3; });
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key_path(), "mass.dry_kg");
  }
  EXPECT_THROW(edited_vehicle([](nlohmann::json& j) { j["mass"]["structure"]["inertia_about_own_cg_kgm2"][1][1] = 0.35; }),
               InputError);
}

TEST(MassProperties, FuelAtTheDryCgAddsMassOnly) {
  const VehicleParams v = paper_vehicle();
  const MassProperties dry = dry_mass_properties(v);
  const MassProperties wet = mass_properties(v, 0.5);
  EXPECT_NEAR(wet.mass_kg, 4.638, 1e-12);
  EXPECT_NEAR(wet.cg_body_m(0), dry.cg_body_m(0), 1e-6);
  // A point mass at (almost) the CG adds (almost) no inertia.
  EXPECT_NEAR((wet.inertia_kgm2 - dry.inertia_kgm2).norm(), 0.0, 1e-7);
}

TEST(MassProperties, TwoTanksAgainstIndependentPointMassSum) {
  const VehicleParams v = edited_vehicle([](nlohmann::json& j) {
    j["fuel"]["tanks"] = nlohmann::json::array(
        {{{"name", "fwd"}, {"position_body_m", {0.7, 0.0, 0.0}}, {"fraction", 0.3}},
         {{"name", "aft"}, {"position_body_m", {0.2, 0.01, 0.0}}, {"fraction", 0.7}}});
  });
  const double fuel = 0.4;
  const MassProperties mp = mass_properties(v, fuel);
  const MassProperties dry = dry_mass_properties(v);
  // Independent: combine (dry body) + two point masses by the parallel-axis theorem.
  const double m1 = 0.3 * fuel, m2 = 0.7 * fuel;
  const Vec3 p1(0.7, 0, 0), p2(0.2, 0.01, 0);
  const double m = dry.mass_kg + m1 + m2;
  const Vec3 cg = (dry.mass_kg * dry.cg_body_m + m1 * p1 + m2 * p2) / m;
  auto shift = [](double mass, const Vec3& r) { return mass * (r.squaredNorm() * Mat3::Identity() - r * r.transpose()); };
  const Mat3 J = dry.inertia_kgm2 + shift(dry.mass_kg, dry.cg_body_m - cg) + shift(m1, p1 - cg) + shift(m2, p2 - cg);
  EXPECT_NEAR(mp.mass_kg, m, 1e-12);
  EXPECT_LT((mp.cg_body_m - cg).norm(), 1e-12);
  EXPECT_LT((mp.inertia_kgm2 - J).norm(), 1e-12);
}

TEST(MassProperties, SequentialDrainEmptiesFirstTankFirst) {
  const VehicleParams v = edited_vehicle([](nlohmann::json& j) {
    j["fuel"]["drain"] = "sequential";
    j["fuel"]["tanks"] = nlohmann::json::array(
        {{{"name", "a"}, {"position_body_m", {0.5, 0.0, 0.0}}, {"fraction", 0.4}},
         {{"name", "b"}, {"position_body_m", {0.3, 0.0, 0.0}}, {"fraction", 0.6}}});
  });
  auto t = tank_fuel_kg(v, 0.5 - 0.1);  // 0.1 kg burnt, from tank a (0.2 kg)
  EXPECT_NEAR(t[0], 0.1, 1e-12);
  EXPECT_NEAR(t[1], 0.3, 1e-12);
  t = tank_fuel_kg(v, 0.2);  // a empty, b lost 0.1
  EXPECT_NEAR(t[0], 0.0, 1e-12);
  EXPECT_NEAR(t[1], 0.2, 1e-12);
}

TEST(MassProperties, RingLayoutForOtherEngineCounts) {
  const VehicleParams v = edited_vehicle([](nlohmann::json& j) { j["engines"]["count"] = 3; });
  const auto mounts = engine_mounts(v);
  ASSERT_EQ(mounts.size(), 3u);
  Vec3 sum = Vec3::Zero();
  for (int k = 0; k < 3; ++k) {
    const double a = kPi / 4 + k * 2 * kPi / 3;
    EXPECT_NEAR(mounts[k].position_body_m(1), 0.125 * std::cos(a), 1e-12);
    EXPECT_NEAR(mounts[k].position_body_m(2), 0.125 * std::sin(a), 1e-12);
    EXPECT_NEAR(mounts[k].install_euler_rad(0), a, 1e-12);
    sum += mounts[k].position_body_m;
  }
  EXPECT_NEAR(sum(1), 0, 1e-12);  // symmetric ring: CG stays on the axis
  EXPECT_NEAR(gimbal_frame_inertia(v), 3 * 0.45 * 0.125 * 0.125, 1e-15);
  const MassProperties mp = mass_properties(v, 0.5);
  EXPECT_NEAR(mp.mass_kg, 3.238 + 3 * 0.45 + 0.5, 1e-12);
  EXPECT_NEAR(mp.cg_body_m(1), 0.0, 1e-12);
  // Inertia stays symmetric positive definite.
  Eigen::SelfAdjointEigenSolver<Mat3> es(mp.inertia_kgm2);
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
}
