#pragma once
// Measurements the experiments make from what a run records: pure functions of plain arrays, so
// each is tested on synthetic data with a known answer (tests/test_analysis.cpp).
#include <cstddef>
#include <vector>

namespace lsm {

// ---- event size distribution -------------------------------------------------------------------

// Maximum-likelihood exponent of a continuous power law p(s) ~ s^-alpha for s >= s_min:
// alpha = 1 + n / sum ln(s_i / s_min), standard error (alpha - 1) / sqrt(n). Sizes below s_min are
// left out; with no usable size, alpha and error are NaN and n = 0.
struct PowerLawFit {
  double alpha = 0, error = 0;
  std::size_t n = 0;
};
PowerLawFit power_law_exponent(const std::vector<double>& sizes, double s_min);

// ---- straight lines ----------------------------------------------------------------------------

// Least-squares line y = intercept + slope x, with the standard error of the slope (NaN with
// fewer than three points) and the rms residual.
struct LineFit {
  double slope = 0, intercept = 0, slope_error = 0, rms_residual = 0;
  std::size_t n = 0;
};
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y);

// ---- stick-slip events -------------------------------------------------------------------------

// Time series of a sheared fault, one entry per sample.
struct FaultSeries {
  std::vector<double> time;
  std::vector<double> slip;      // fault slip (from particle displacements across the fault)
  std::vector<double> stress;    // shear stress on the fault
  std::vector<double> elastic;   // elastic energy
  std::vector<double> plate;     // driving plate displacement
};

struct EventCriteria {
  double slip_rate_threshold = 0;  // a sample interval is slipping when its slip rate exceeds this
  double merge_gap = 0;            // quiet gaps shorter than this (time) join two slipping runs
  double fault_length = 1;         // size = slip * fault_length (moment-like, per unit thickness)
};

// One event: from the first sample of its first slipping interval to the last sample of its last.
struct SlipEvent {
  std::size_t first = 0, last = 0;  // sample indices
  double start_time = 0, duration = 0, slip = 0;
  double stress_drop = 0;      // stress at the start minus its minimum over the event
  double energy_released = 0;  // elastic energy at the start minus its minimum over the event
  double size = 0;
};
std::vector<SlipEvent> detect_events(const FaultSeries& s, const EventCriteria& c);

// Loading stiffness d(stress)/d(plate displacement) while the fault is stuck: one least-squares
// slope over all quiet stretches between consecutive events (each with its own intercept); with
// fewer than two events, the quiet stretches before and after. NaN when no stretch has 3 samples.
double loading_stiffness(const FaultSeries& s, const std::vector<SlipEvent>& events);

// ---- strain gauge ------------------------------------------------------------------------------

// Least-squares affine field u = u0 + G x fitted to displacements (ux, uy) at reference positions
// (x, y): the small strain exx = G_xx, eyy = G_yy, exy = (G_xy + G_yx)/2 (tensor shear), the
// rotation (G_yx - G_xy)/2, and the rms residual displacement the field leaves.
struct StrainFit {
  double exx = 0, eyy = 0, exy = 0, rotation = 0;
  double u0x = 0, u0y = 0;  // displacement at the centroid of the gauge's particles
  double rms_residual = 0;
  std::size_t n = 0;
};
StrainFit fit_affine_strain(const std::vector<double>& x, const std::vector<double>& y,
                            const std::vector<double>& ux, const std::vector<double>& uy);

// ---- wave arrivals -----------------------------------------------------------------------------

// Time of the first pulse's peak of |v| on a receiver's trace: the first sample above
// `fraction` of the trace's largest |v| starts the pulse, the next local maximum is its peak,
// refined by a parabola through the three samples around it. NaN when the trace is all zero.
double first_peak_time(const std::vector<double>& time, const std::vector<double>& v,
                       double fraction = 0.5);
// First time |v| reaches `level`, linearly interpolated between samples; NaN if it never does.
double threshold_crossing_time(const std::vector<double>& time, const std::vector<double>& v,
                               double level);
// Wave speed: least-squares slope of distance against arrival time over the receivers.
LineFit wave_speed(const std::vector<double>& distances, const std::vector<double>& arrivals);

// ---- velocity profile across a shear layer -----------------------------------------------------

// Mean of a quantity (vx) in equal bins of y over [lo, hi]; accumulates over samples, so the
// profile is time-averaged. Values outside [lo, hi) are ignored.
struct VelocityProfile {
  VelocityProfile(double lo, double hi, std::size_t bins);
  void add(double y, double value);
  std::size_t bins() const { return sum.size(); }
  double centre(std::size_t b) const { return lo + (b + 0.5) * width; }
  double mean(std::size_t b) const { return count[b] > 0 ? sum[b] / count[b] : 0.0; }
  // Bin centres and means of the bins that received any value, in increasing y.
  void occupied(std::vector<double>& y, std::vector<double>& mean_value) const;

  double lo, hi, width;
  std::vector<double> sum;
  std::vector<double> count;
};

// Width of the shear zone: the distance in y between where a profile (increasing y) crosses 10%
// and 90% of its jump from v_lo to v_hi, each crossing linearly interpolated (the first crossing
// from below for 10%, the last crossing from above for 90%; a falling profile works the same).
// NaN when the jump is zero or a level is never crossed.
double localisation_width(const std::vector<double>& y, const std::vector<double>& v, double v_lo,
                          double v_hi);
// The same with the jump between the profile's first and last values.
double localisation_width(const std::vector<double>& y, const std::vector<double>& v);

// ---- crack pattern of a fractured block --------------------------------------------------------

// Broken bonds given by their midpoints (x, y) and directions (dx, dy), the load along y.
// bond_angle_mean: the mean angle of the bonds' directions from the load axis, degrees in
// [0, 90] (45 with no preferred direction; tensile cracks along the load break bonds near 90).
// The band of thickness band_width that holds the most midpoints, over directions 0-179 degrees
// in steps of 1: band_angle is its direction from the load axis folded into [0, 90] (the
// fracture angle), band_fraction the fraction of broken bonds inside it. NaN with no bond.
struct CrackPattern {
  double bond_angle_mean = 0, band_angle = 0, band_fraction = 0;
  std::size_t n = 0;
};
CrackPattern crack_pattern(const std::vector<double>& x, const std::vector<double>& y,
                           const std::vector<double>& dx, const std::vector<double>& dy, double band_width);

}  // namespace lsm
