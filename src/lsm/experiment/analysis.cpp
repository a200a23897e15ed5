#include "lsm/experiment/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lsm {

namespace {
constexpr double nan = std::numeric_limits<double>::quiet_NaN();
}

PowerLawFit power_law_exponent(const std::vector<double>& sizes, double s_min) {
  PowerLawFit fit{nan, nan, 0};
  if (!(s_min > 0)) return fit;
  double log_sum = 0;
  for (double s : sizes) {
    if (!(s >= s_min)) continue;
    log_sum += std::log(s / s_min);
    ++fit.n;
  }
  if (fit.n == 0 || log_sum <= 0) {
    fit.n = 0;
    return fit;
  }
  const double n = static_cast<double>(fit.n);
  fit.alpha = 1.0 + n / log_sum;
  fit.error = (fit.alpha - 1.0) / std::sqrt(n);
  return fit;
}

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  LineFit f{nan, nan, nan, nan, std::min(x.size(), y.size())};
  if (f.n < 2) return f;
  const double n = static_cast<double>(f.n);
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < f.n; ++i) { mx += x[i]; my += y[i]; }
  mx /= n; my /= n;
  double sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < f.n; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  if (sxx <= 0) return f;
  f.slope = sxy / sxx;
  f.intercept = my - f.slope * mx;
  double ss = 0;
  for (std::size_t i = 0; i < f.n; ++i) {
    const double r = y[i] - f.intercept - f.slope * x[i];
    ss += r * r;
  }
  f.rms_residual = std::sqrt(ss / n);
  if (f.n > 2) f.slope_error = std::sqrt(ss / (n - 2) / sxx);
  return f;
}

std::vector<SlipEvent> detect_events(const FaultSeries& s, const EventCriteria& c) {
  const std::size_t n = std::min({s.time.size(), s.slip.size(), s.stress.size(),
                                  s.elastic.size(), s.plate.size()});
  // Slipping runs of sample intervals [a, b] (samples a .. b), gaps shorter than merge_gap closed.
  std::vector<std::pair<std::size_t, std::size_t>> runs;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double dt = s.time[k + 1] - s.time[k];
    if (!(dt > 0)) continue;
    if ((s.slip[k + 1] - s.slip[k]) / dt <= c.slip_rate_threshold) continue;
    if (!runs.empty() && (k == runs.back().second ||
                          s.time[k] - s.time[runs.back().second] < c.merge_gap))
      runs.back().second = k + 1;
    else
      runs.emplace_back(k, k + 1);
  }
  std::vector<SlipEvent> events;
  events.reserve(runs.size());
  for (const auto& [a, b] : runs) {
    SlipEvent e;
    e.first = a;
    e.last = b;
    e.start_time = s.time[a];
    e.duration = s.time[b] - s.time[a];
    e.slip = s.slip[b] - s.slip[a];
    double stress_min = s.stress[a], energy_min = s.elastic[a];
    for (std::size_t k = a; k <= b; ++k) {
      stress_min = std::min(stress_min, s.stress[k]);
      energy_min = std::min(energy_min, s.elastic[k]);
    }
    e.stress_drop = s.stress[a] - stress_min;
    e.energy_released = s.elastic[a] - energy_min;
    e.size = e.slip * c.fault_length;
    events.push_back(e);
  }
  return events;
}

double loading_stiffness(const FaultSeries& s, const std::vector<SlipEvent>& events) {
  const std::size_t n = std::min({s.time.size(), s.stress.size(), s.plate.size()});
  std::vector<std::pair<std::size_t, std::size_t>> quiet;  // sample ranges [a, b]
  for (std::size_t e = 0; e + 1 < events.size(); ++e)
    quiet.emplace_back(events[e].last, events[e + 1].first);
  if (events.size() < 2 && n > 0) {
    if (events.empty()) {
      quiet.emplace_back(0, n - 1);
    } else {
      quiet.emplace_back(0, events.front().first);
      quiet.emplace_back(events.back().last, n - 1);
    }
  }
  // Pooled slope with one intercept per stretch: sum of covariances over sum of variances.
  double sxx = 0, sxy = 0;
  bool any = false;
  for (const auto& [a, b] : quiet) {
    if (b < a + 2 || b >= n) continue;
    const double m = static_cast<double>(b - a + 1);
    double mx = 0, my = 0;
    for (std::size_t k = a; k <= b; ++k) { mx += s.plate[k]; my += s.stress[k]; }
    mx /= m; my /= m;
    for (std::size_t k = a; k <= b; ++k) {
      sxx += (s.plate[k] - mx) * (s.plate[k] - mx);
      sxy += (s.plate[k] - mx) * (s.stress[k] - my);
    }
    any = true;
  }
  return any && sxx > 0 ? sxy / sxx : nan;
}

StrainFit fit_affine_strain(const std::vector<double>& x, const std::vector<double>& y,
                            const std::vector<double>& ux, const std::vector<double>& uy) {
  StrainFit f;
  f.n = std::min({x.size(), y.size(), ux.size(), uy.size()});
  if (f.n < 3) {
    f.exx = f.eyy = f.exy = f.rotation = f.u0x = f.u0y = f.rms_residual = nan;
    return f;
  }
  const double n = static_cast<double>(f.n);
  double mx = 0, my = 0, mux = 0, muy = 0;
  for (std::size_t i = 0; i < f.n; ++i) { mx += x[i]; my += y[i]; mux += ux[i]; muy += uy[i]; }
  mx /= n; my /= n; mux /= n; muy /= n;
  // Centred normal equations: [Sxx Sxy; Sxy Syy] [G_ax; G_ay] = [S_x u_a; S_y u_a].
  double sxx = 0, sxy = 0, syy = 0, sxux = 0, syux = 0, sxuy = 0, syuy = 0;
  for (std::size_t i = 0; i < f.n; ++i) {
    const double dx = x[i] - mx, dy = y[i] - my, dux = ux[i] - mux, duy = uy[i] - muy;
    sxx += dx * dx; sxy += dx * dy; syy += dy * dy;
    sxux += dx * dux; syux += dy * dux; sxuy += dx * duy; syuy += dy * duy;
  }
  const double det = sxx * syy - sxy * sxy;
  if (!(det > 1e-12 * (sxx * syy))) {  // collinear particles: the gradient is undetermined
    f.exx = f.eyy = f.exy = f.rotation = f.rms_residual = nan;
    f.u0x = mux; f.u0y = muy;
    return f;
  }
  const double gxx = (syy * sxux - sxy * syux) / det, gxy = (sxx * syux - sxy * sxux) / det;
  const double gyx = (syy * sxuy - sxy * syuy) / det, gyy = (sxx * syuy - sxy * sxuy) / det;
  f.exx = gxx;
  f.eyy = gyy;
  f.exy = 0.5 * (gxy + gyx);
  f.rotation = 0.5 * (gyx - gxy);
  f.u0x = mux;
  f.u0y = muy;
  double ss = 0;
  for (std::size_t i = 0; i < f.n; ++i) {
    const double dx = x[i] - mx, dy = y[i] - my;
    const double rx = ux[i] - mux - gxx * dx - gxy * dy, ry = uy[i] - muy - gyx * dx - gyy * dy;
    ss += rx * rx + ry * ry;
  }
  f.rms_residual = std::sqrt(ss / n);
  return f;
}

double first_peak_time(const std::vector<double>& time, const std::vector<double>& v,
                       double fraction) {
  const std::size_t n = std::min(time.size(), v.size());
  double peak = 0;
  for (std::size_t k = 0; k < n; ++k) peak = std::max(peak, std::abs(v[k]));
  if (!(peak > 0)) return nan;
  std::size_t k = 0;
  while (k < n && std::abs(v[k]) < fraction * peak) ++k;
  while (k + 1 < n && std::abs(v[k + 1]) >= std::abs(v[k])) ++k;
  if (k == 0 || k + 1 >= n) return time[k];
  // Parabola through the three samples around the peak (uniform or not).
  const double t0 = time[k - 1], t1 = time[k], t2 = time[k + 1];
  const double a0 = std::abs(v[k - 1]), a1 = std::abs(v[k]), a2 = std::abs(v[k + 1]);
  const double d1 = (a1 - a0) / (t1 - t0), d2 = (a2 - a1) / (t2 - t1);
  const double curvature = (d2 - d1) / (t2 - t0);  // half the second derivative
  if (!(curvature < 0)) return t1;
  // a(t) = a1 + d_mid (t - t1) + curvature (t - t1)^2 with d_mid the slope at t1.
  const double slope_at_t1 = d1 + curvature * (t1 - t0);
  const double t = t1 - slope_at_t1 / (2 * curvature);
  return std::clamp(t, t0, t2);
}

double threshold_crossing_time(const std::vector<double>& time, const std::vector<double>& v,
                               double level) {
  const std::size_t n = std::min(time.size(), v.size());
  for (std::size_t k = 0; k < n; ++k) {
    const double a = std::abs(v[k]);
    if (a < level) continue;
    if (k == 0) return time[0];
    const double b = std::abs(v[k - 1]);
    return time[k - 1] + (level - b) / (a - b) * (time[k] - time[k - 1]);
  }
  return nan;
}

LineFit wave_speed(const std::vector<double>& distances, const std::vector<double>& arrivals) {
  return fit_line(arrivals, distances);
}

VelocityProfile::VelocityProfile(double lo_, double hi_, std::size_t bins)
    : lo(lo_), hi(hi_), width((hi_ - lo_) / static_cast<double>(std::max<std::size_t>(bins, 1))),
      sum(std::max<std::size_t>(bins, 1), 0.0), count(std::max<std::size_t>(bins, 1), 0.0) {}

void VelocityProfile::add(double y, double value) {
  if (!(y >= lo && y < hi)) return;
  const auto b = std::min(static_cast<std::size_t>((y - lo) / width), sum.size() - 1);
  sum[b] += value;
  count[b] += 1;
}

void VelocityProfile::occupied(std::vector<double>& y, std::vector<double>& mean_value) const {
  y.clear();
  mean_value.clear();
  for (std::size_t b = 0; b < sum.size(); ++b) {
    if (count[b] <= 0) continue;
    y.push_back(centre(b));
    mean_value.push_back(mean(b));
  }
}

double localisation_width(const std::vector<double>& y, const std::vector<double>& v, double v_lo,
                          double v_hi) {
  const std::size_t n = std::min(y.size(), v.size());
  const double jump = v_hi - v_lo;
  if (n < 2 || !(std::abs(jump) > 0)) return nan;
  auto level_of = [&](std::size_t k) { return (v[k] - v_lo) / jump; };  // 0 at v_lo, 1 at v_hi
  // Where the segment k..k+1 crosses `level`, interpolated.
  auto cross = [&](std::size_t k, double level) {
    const double a = level_of(k), b = level_of(k + 1);
    return y[k] + (level - a) / (b - a) * (y[k + 1] - y[k]);
  };
  double y10 = nan, y90 = nan;
  for (std::size_t k = 0; k + 1 < n; ++k)
    if (level_of(k) < 0.1 && level_of(k + 1) >= 0.1) { y10 = cross(k, 0.1); break; }
  for (std::size_t k = n - 1; k-- > 0;)
    if (level_of(k) <= 0.9 && level_of(k + 1) > 0.9) { y90 = cross(k, 0.9); break; }
  return y90 - y10;
}

double localisation_width(const std::vector<double>& y, const std::vector<double>& v) {
  const std::size_t n = std::min(y.size(), v.size());
  if (n < 2) return nan;
  return localisation_width(y, v, v.front(), v.back());
}

CrackPattern crack_pattern(const std::vector<double>& x, const std::vector<double>& y,
                           const std::vector<double>& dx, const std::vector<double>& dy, double band_width) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  constexpr double degree = 3.14159265358979323846 / 180.0;
  CrackPattern out{nan, nan, nan, x.size()};
  if (x.empty()) return out;
  double angles = 0;
  for (std::size_t k = 0; k < x.size(); ++k) angles += std::atan2(std::abs(dx[k]), std::abs(dy[k]));
  out.bond_angle_mean = angles / static_cast<double>(x.size()) / degree;
  // For each direction, the midpoints' offsets across the band, sorted: the most inside any
  // window of band_width is a two-pointer sweep; among equal counts the window whose offsets
  // spread least (the band best aligned with the crack) wins.
  std::vector<double> offset(x.size());
  std::size_t best = 0;
  double best_spread = 0;
  int best_angle = 0;
  for (int a = 0; a < 180; ++a) {
    const double t = a * degree;  // band direction (sin t, cos t): t from the load axis y
    for (std::size_t k = 0; k < x.size(); ++k) offset[k] = x[k] * std::cos(t) - y[k] * std::sin(t);
    std::sort(offset.begin(), offset.end());
    double sum = 0, sum2 = 0;
    for (std::size_t lo = 0, hi = 0; hi < offset.size(); ++hi) {
      sum += offset[hi], sum2 += offset[hi] * offset[hi];
      while (offset[hi] - offset[lo] > band_width) sum -= offset[lo], sum2 -= offset[lo] * offset[lo], ++lo;
      const std::size_t n = hi - lo + 1;
      const double spread = sum2 / n - (sum / n) * (sum / n);
      if (n > best || (n == best && spread < best_spread)) { best = n; best_spread = spread; best_angle = a; }
    }
  }
  out.band_angle = best_angle <= 90 ? best_angle : 180 - best_angle;
  out.band_fraction = static_cast<double>(best) / static_cast<double>(x.size());
  return out;
}

}  // namespace lsm
