// The JR3 force sensor as a device (forcer.sensing.jr3.JR3Sensor binds it; the simulated arm
// of hardware/sim/arm.hpp feeds it the plant's load): the true wrench on the transducer to
// signed 12-bit counts (gain, bias, a bias drifting in time, seeded Gaussian noise), the
// 11-word packet with its checksum, one conversion per cycle (a sample latched at cycle k is
// readable from cycle k + 1 on) and the first-order low-pass ahead of the conversion.
//
// Written once: the Python arm and the compiled servo loop both drive this code. Its state is
// plain numbers, the noise generator's included: the noise of the n-th noisy conversion is a
// function of (seed, n) alone (splitmix64 at a counter, then Box-Muller), so the generator's
// state is the counter `draws`.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace forcer {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec6i = Eigen::Matrix<int, 6, 1>;
using Packet = Eigen::Matrix<std::uint16_t, 11, 1>;

constexpr int COUNT_MIN = -2048, COUNT_MAX = 2047;
constexpr std::uint16_t HEADER_WORD = 0x4A52, TRAILER_WORD = 0x5AA5;

// JR3Spec and JR3Defects in the device's units (sensor frame S, about its centre So)
struct Jr3Constants {
  long cycle_us = 10000;                 // one conversion
  Vec6 counts_per_unit = Vec6::Ones();   // 2048 / full scale (1/N, 1/(N m))
  Vec6 gain = Vec6::Ones();              // multiplicative, per axis
  Vec6 bias_So_S = Vec6::Zero();         // N, N m at time 0
  Vec6 drift_per_min = Vec6::Zero();     // the bias's ramp: N/min, N m/min (thermal drift)
  Vec6 noise_std = Vec6::Zero();         // N, N m, before rounding
  std::uint64_t seed = 0;                // the noise generator's
};

// what the device holds between calls
struct Jr3State {
  bool converting = false;               // a sample latched, its conversion under way
  Packet converting_words = Packet::Zero();
  long converting_index = -1;            // its cycle index
  bool finished = false;                 // the newest finished sample
  Packet finished_words = Packet::Zero();
  long finished_index = -1;
  long read_index = -1;                  // the cycle index of the newest sample read
  bool filtering = false;                // the low-pass has started
  Vec6 lowpassed_So_S = Vec6::Zero();    // its output (N, N m)
  std::uint64_t draws = 0;               // noisy conversions so far: the noise generator's state
};

// the packet of one sample (jr3.encode_packet): header, status (saturation flags, sequence
// number mod 256), the six counts, the checksum (odd weights), the trailer twice
Packet encode_packet(const Vec6i& counts, int flags, long sequence);

// the n-th standard normal of a seeded stream (n = 6 draws + axis)
double standard_normal(std::uint64_t seed, std::uint64_t n);

class Jr3 {
 public:
  Jr3Constants constants;
  Jr3State state;

  // JR3Sensor.convert: counts = round((gain F + bias + drift t + noise) / count size),
  // clipped to 12 bits, and the saturation flags; t = time_us (the latch's); false: the
  // wrench is not finite (nothing is drawn then)
  bool convert(const Vec6& wrench_So_S, long time_us, Vec6i& counts, int& flags);
  // JR3Sensor.update: advance to time_us; latch the wrench if a cycle began since the last
  // latch; false: not finite (JR3Sensor raises SensorFault)
  bool update(long time_us, const Vec6& wrench_So_S);
  // the low-pass after one plant step with the load (weight: JR3Spec.lowpass_weight of the
  // step); the first load starts it
  const Vec6& low_pass(const Vec6& wrench_So_S, double weight);
  // a finished sample not read yet at time_us (JR3Sensor.read_packet would return it)
  bool sample_ready(long time_us);
  // read it: its packet (call sample_ready first)
  const Packet& take();

 private:
  void promote(long index_now);
};

}  // namespace forcer
