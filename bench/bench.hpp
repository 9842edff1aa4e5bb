// The benchmark command's sections. Each bench/*.cpp registers one or more
// sections with a static SectionRegistration; `boram_bench` runs every
// section in name order, `boram_bench NAME...` only those named.
#pragma once

#include <algorithm>
#include <cmath>
#include <ctime>
#include <functional>
#include <string>
#include <vector>

namespace boram::bench {

struct Options {
  int runs = 50;          // Monte-Carlo runs per table cell
  unsigned seed = 12345;  // of the random phases
  bool quick = false;     // fewer cells and runs (a smoke test)
  bool ablation = false;  // also the variants a design choice was made against
};

struct Section {
  std::string name;
  std::string description;
  std::function<void(const Options&)> run;
};

std::vector<Section>& sections();

// CPU time of this process: wall time is meaningless on a shared machine.
inline double cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// A sample of values: mean, spread (n - 1), RMS and largest magnitude (NaN
// when too few).
struct Stats {
  std::vector<double> x;
  void add(double v) { x.push_back(v); }
  double mean() const {
    double s = 0;
    for (double v : x) s += v;
    return x.empty() ? NAN : s / static_cast<double>(x.size());
  }
  double sd() const {
    const double m = mean();
    double s = 0;
    for (double v : x) s += (v - m) * (v - m);
    return x.size() < 2 ? NAN : std::sqrt(s / static_cast<double>(x.size() - 1));
  }
  double rms() const {
    double s = 0;
    for (double v : x) s += v * v;
    return x.empty() ? NAN : std::sqrt(s / static_cast<double>(x.size()));
  }
  double max_abs() const {
    double m = 0;
    for (double v : x) m = std::max(m, std::abs(v));
    return x.empty() ? NAN : m;
  }
};

struct SectionRegistration {
  SectionRegistration(std::string name, std::string description,
                      std::function<void(const Options&)> run);
};

}  // namespace boram::bench
