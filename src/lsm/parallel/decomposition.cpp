#include "lsm/parallel/decomposition.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "lsm/core/error.hpp"

namespace lsm::parallel {

GridShape choose_grid(int ranks, const Box& box, double min_extent) {
  if (ranks < 1) throw InputError("decomposition: the rank count must be at least 1");
  GridShape best{0, 0};
  double best_perimeter = 0;
  for (int px = ranks; px >= 1; --px) {  // descending, so the first of equal perimeters has more columns
    if (ranks % px) continue;
    const int py = ranks / px;
    const double a = box.length[0] / px, b = box.length[1] / py;
    if (a < min_extent || b < min_extent) continue;
    const double perimeter = a + b;
    if (best.px == 0 || perimeter < best_perimeter) best = {px, py}, best_perimeter = perimeter;
  }
  if (best.px == 0)
    throw InputError("decomposition: no grid of " + std::to_string(ranks) +
                     " sub-domains keeps each at least " + std::to_string(min_extent) +
                     " (the ghost width) wide and high");
  return best;
}

Decomposition::Decomposition(const Box& box, int ranks, double ghost_width)
    : Decomposition(box, choose_grid(ranks, box, ghost_width), ghost_width) {}

Decomposition::Decomposition(const Box& box, GridShape shape, double ghost_width)
    : box_(box), shape_(shape), width_(ghost_width) {
  if (shape.px < 1 || shape.py < 1) throw InputError("decomposition: px and py must be at least 1");
  if (!(ghost_width > 0)) throw InputError("decomposition: the ghost width must be positive");
  if (box.length[0] / shape.px < ghost_width || box.length[1] / shape.py < ghost_width)
    throw InputError("decomposition: sub-domains of " + std::to_string(shape.px) + " x " +
                     std::to_string(shape.py) + " are narrower than the ghost width");
  const int p[2] = {shape.px, shape.py};
  neighbours_.resize(ranks());
  for (int r = 0; r < ranks(); ++r) {
    const auto c = cell_of(r);
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (dx == 0 && dy == 0) continue;
        const int d[2] = {dx, dy};
        int j[2];
        std::array<std::int8_t, 2> shift{0, 0};
        bool exists = true;
        for (int a = 0; a < 2; ++a) {
          j[a] = c[a] + d[a];
          // Leaving through the low edge lands on the high side: positions there are x + L.
          if (j[a] < 0 || j[a] >= p[a]) {
            if (!box.periodic[a]) { exists = false; break; }
            shift[a] = static_cast<std::int8_t>(j[a] < 0 ? 1 : -1);
            j[a] = (j[a] + p[a]) % p[a];
          }
        }
        if (exists) neighbours_[r].push_back({j[1] * shape.px + j[0], shift});
      }
  }
}

double Decomposition::edge(int axis, int i) const {
  const int p = axis == 0 ? shape_.px : shape_.py;
  return box_.lo[axis] + box_.length[axis] * i / p;
}

std::array<double, 2> Decomposition::lo(int rank) const {
  const auto c = cell_of(rank);
  return {edge(0, c[0]), edge(1, c[1])};
}
std::array<double, 2> Decomposition::hi(int rank) const {
  const auto c = cell_of(rank);
  return {edge(0, c[0] + 1), edge(1, c[1] + 1)};
}

int Decomposition::cell_along(int axis, double p) const {
  const int n = axis == 0 ? shape_.px : shape_.py;
  double q = box_.wrap(axis, p);
  if (box_.periodic[axis] && q >= box_.lo[axis] + box_.length[axis]) q -= box_.length[axis];
  int i = static_cast<int>(std::floor((q - box_.lo[axis]) / box_.length[axis] * n));
  i = std::clamp(i, 0, n - 1);
  // The division may round across an edge: settle against the same edges that lo()/hi() report.
  if (i > 0 && q < edge(axis, i)) --i;
  if (i < n - 1 && q >= edge(axis, i + 1)) ++i;
  return i;
}

int Decomposition::owner(double x, double y) const {
  return cell_along(1, y) * shape_.px + cell_along(0, x);
}

double Decomposition::distance_to(int rank, double x, double y) const {
  const auto l = lo(rank), h = hi(rank);
  const double gx = std::max({l[0] - x, 0.0, x - h[0]});
  const double gy = std::max({l[1] - y, 0.0, y - h[1]});
  return std::hypot(gx, gy);
}

void Decomposition::ghost_destinations(int owner_rank, double x, double y,
                                       std::vector<Neighbour>& out) const {
  out.clear();
  for (const auto& n : neighbours_[owner_rank])
    if (distance_to(n.rank, x + n.shift[0] * box_.length[0], y + n.shift[1] * box_.length[1]) < width_)
      out.push_back(n);
}

CommVolume Decomposition::comm_volume(int rank, double density, double bytes_per_ghost) const {
  const auto c = cell_of(rank);
  const int p[2] = {shape_.px, shape_.py};
  bool low[2], high[2];  // a neighbour across the low / high side along each axis
  for (int a = 0; a < 2; ++a) {
    low[a] = c[a] > 0 || box_.periodic[a];
    high[a] = c[a] < p[a] - 1 || box_.periodic[a];
  }
  const double a = box_.length[0] / p[0], b = box_.length[1] / p[1], w = width_;
  const double sides = w * (b * (low[0] + high[0]) + a * (low[1] + high[1]));
  const int corners = (low[0] && low[1]) + (low[0] && high[1]) + (high[0] && low[1]) +
                      (high[0] && high[1]);
  const double area = sides + corners * std::numbers::pi * w * w / 4;
  return {area, density * area, density * area * bytes_per_ghost};
}

}  // namespace lsm::parallel
