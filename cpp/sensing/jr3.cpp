// The JR3 device; see jr3.hpp. Each function names its place in forcer.sensing.jr3.
#include "sensing/jr3.hpp"

#include <cmath>

namespace forcer {

namespace {

// splitmix64 (Steele, Lea and Flood 2014) at position n of the stream seeded by `seed`: the
// generator's state after n + 1 steps is seed + (n + 1) gamma, its output that state mixed
std::uint64_t splitmix64(std::uint64_t seed, std::uint64_t n) {
  std::uint64_t z = seed + (n + 1) * 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

// a uniform number in (0, 1): the 53 high bits, centred in their interval
double uniform(std::uint64_t seed, std::uint64_t n) {
  return (static_cast<double>(splitmix64(seed, n) >> 11) + 0.5) * 0x1.0p-53;
}

}  // namespace

// Box-Muller on the pair of uniforms (2 k, 2 k + 1), k = n / 2: cosine for even n, sine for odd
double standard_normal(std::uint64_t seed, std::uint64_t n) {
  const std::uint64_t pair = n / 2;
  const double r = std::sqrt(-2.0 * std::log(uniform(seed, 2 * pair)));
  const double angle = 2.0 * M_PI * uniform(seed, 2 * pair + 1);
  return n % 2 == 0 ? r * std::cos(angle) : r * std::sin(angle);
}

// jr3._packet_words with _checksum
Packet encode_packet(const Vec6i& counts, int flags, long sequence) {
  Packet p;
  p[0] = HEADER_WORD;
  p[1] = static_cast<std::uint16_t>((flags | ((sequence % 256) << 8)) & 0xFFFF);
  for (int i = 0; i < 6; ++i) p[2 + i] = static_cast<std::uint16_t>(counts[i] & 0xFFFF);
  std::uint32_t checksum = 0;
  for (int k = 0; k < 8; ++k) checksum += static_cast<std::uint32_t>(2 * k + 1) * p[k];
  p[8] = static_cast<std::uint16_t>(checksum & 0xFFFF);
  p[9] = p[10] = TRAILER_WORD;
  return p;
}

// JR3Sensor._convert
bool Jr3::convert(const Vec6& w, long time_us, Vec6i& counts, int& flags) {
  const Jr3Constants& c = constants;
  for (int i = 0; i < 6; ++i)
    if (!std::isfinite(w[i])) return false;
  const bool noisy = (c.noise_std.array() > 0.0).any();
  const bool drifting = (c.drift_per_min.array() != 0.0).any();
  const bool ideal = !noisy && !drifting && (c.bias_So_S.array() == 0.0).all() &&
                     (c.gain.array() == 1.0).all();
  double noise[6] = {0, 0, 0, 0, 0, 0};
  if (noisy) {
    for (int i = 0; i < 6; ++i)
      noise[i] = standard_normal(c.seed, 6 * state.draws + i) * c.noise_std[i];
    state.draws += 1;
  }
  const double minutes = static_cast<double>(time_us) / 60e6;
  flags = 0;
  for (int i = 0; i < 6; ++i) {
    // gain 1, no bias, drift or noise: 1 F + 0 = F, the same count
    const double scaled =
        ideal ? w[i] * c.counts_per_unit[i]
              : (c.gain[i] * w[i] + (c.bias_So_S[i] + c.drift_per_min[i] * minutes) + noise[i]) *
                    c.counts_per_unit[i];
    double raw = std::nearbyint(scaled);  // half to even, as Python's round
    if (!(raw >= COUNT_MIN && raw <= COUNT_MAX)) {  // beyond 12 bits: saturated, clipped
      flags |= 1 << i;
      raw = raw > 0 ? COUNT_MAX : COUNT_MIN;
    }
    counts[i] = static_cast<int>(raw);
  }
  return true;
}

// JR3Sensor._promote
void Jr3::promote(long index_now) {
  if (state.converting && state.converting_index < index_now) {
    state.finished_words = state.converting_words;
    state.finished_index = state.converting_index;
    state.finished = true;
    state.converting = false;
  }
}

// JR3Sensor.update
bool Jr3::update(long time_us, const Vec6& wrench_So_S) {
  const long index = time_us / constants.cycle_us;
  promote(index);
  if (index <= state.converting_index) return true;
  Vec6i counts;
  int flags = 0;
  if (!convert(wrench_So_S, time_us, counts, flags)) return false;
  state.converting_words = encode_packet(counts, flags, index);
  state.converting = true;
  state.converting_index = index;
  return true;
}

// JR3Sensor.low_pass: y <- y + w (F - y)
const Vec6& Jr3::low_pass(const Vec6& wrench_So_S, double weight) {
  if (!state.filtering) {
    state.lowpassed_So_S = wrench_So_S;
    state.filtering = true;
  } else {
    for (int i = 0; i < 6; ++i)
      state.lowpassed_So_S[i] += weight * (wrench_So_S[i] - state.lowpassed_So_S[i]);
  }
  return state.lowpassed_So_S;
}

// JR3Sensor.read_packet, its check
bool Jr3::sample_ready(long time_us) {
  promote(time_us / constants.cycle_us);
  return state.finished && state.finished_index > state.read_index;
}

// JR3Sensor.read_packet, its read
const Packet& Jr3::take() {
  state.read_index = state.finished_index;
  return state.finished_words;
}

}  // namespace forcer
