// Software in the loop, the plant's side: a FlightSoftwareLink
// (vtvl/flight_software_link.hpp) whose flight software is another process
// (core/sil/fsw_lcm.c, `vtvl fsw`), reached over LCM with the vehicle's own
// messages (schemas/lcm/sil/). run_closed_loop_linked flies the plant with it.
//
//   sense(t, samples)   publishes each sample on its sensor's channel, then a
//                       tick_t (the plant's clock at t, the sample count);
//   lock-step           the plant then waits for the fsw_status_t and the
//                       command_t of that tick (deterministic: with the
//                       flight software's wall-time cap off, the flight is the
//                       in-process one bit for bit);
//   real time           the plant runs on the wall clock (t = wall time since
//                       the start) and applies the latest command received;
//                       command latency (tick publish -> the control
//                       instant's command received) and deadline misses (no
//                       command of a control instant before the next one) are
//                       measured.
// No command within the command timeout (the flight software died or hangs):
// FlightSoftwareLost, the plant's flight is aborted.
#pragma once
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "vtvl/flight_software_link.hpp"

namespace vtvl::sil {

struct PlantLinkOptions {
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0";
  bool lockstep = true;
  bool flight_test = true;           // the landing mode the plant flies (the flight software must fly it too)
  double control_period_s = 0.1;
  int n_control_steps = 600;
  double compute_delay_s = 0.01;     // lock-step: the command applies this long after its control instant
  double command_timeout_s = 2.0;    // wall time without the awaited command: the flight is aborted [s]
  double startup_timeout_s = 60.0;   // wall time for the flight software to answer the start [s]
  std::string meta_json;             // published on VTVL_SIL_META at the start and the end (recordings)
};

// Real-time measurements (zeros in lock-step).
struct LinkTiming {
  std::vector<double> command_latency_s;  // per control instant answered
  int control_instants = 0;               // control instants the plant published
  int deadline_misses = 0;                // of them, not answered before the next control instant
  double max_behind_s = 0;                // the plant's largest lag behind the wall clock [s]
};

struct FlightSoftwareLost : std::runtime_error {
  FlightSoftwareLost(const std::string& what, double t) : std::runtime_error(what), t_s(t) {}
  double t_s;  // plant time [s]
};

class PlantLink : public FlightSoftwareLink {
 public:
  virtual const LinkTiming& timing() const = 0;
  virtual void finish() = 0;  // tells the flight software the flight is over
};

// Throws std::runtime_error naming the URL when LCM cannot be opened.
std::unique_ptr<PlantLink> make_plant_link(const PlantLinkOptions& options);

}  // namespace vtvl::sil
