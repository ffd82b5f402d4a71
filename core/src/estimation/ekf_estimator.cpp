// The EKF behind the flight software's Estimator interface.
#include "vtvl/ekf.hpp"
#include "vtvl/flight_software.hpp"

namespace vtvl {

namespace {

class EkfEstimator : public Estimator {
 public:
  EkfEstimator(const VehicleParams& v, const ControllerParams& c) {
    ekf_.setup(v, ekf_settings(c.ekf));
    commands_.reserve(4);
  }
  void reset(const State& x0) override { ekf_.reset(0.0, x0); }
  void update(double t_s, const Input& u_before, double t_switch_s, const Input& u_after,
              const std::vector<SensorSample>& samples) override {
    if (t_s <= ekf_.time_s()) return;
    commands_.clear();
    commands_.push_back(EkfCommand{ekf_.time_s(), u_before});
    if (t_switch_s > ekf_.time_s() && t_switch_s < t_s) commands_.push_back(EkfCommand{t_switch_s, u_after});
    else if (t_switch_s <= ekf_.time_s()) commands_.front().u = u_after;
    ekf_.update(t_s, samples, commands_);
  }
  State state() const override { return ekf_.state(); }
  Vec3 play_rad() const override { return ekf_.play_rad(); }

 private:
  Ekf ekf_;
  std::vector<EkfCommand> commands_;
};

}  // namespace

std::unique_ptr<Estimator> make_ekf_estimator(const VehicleParams& v, const ControllerParams& c) {
  return std::make_unique<EkfEstimator>(v, c);
}

}  // namespace vtvl
