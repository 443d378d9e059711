#include "grasplab/sim/table.hpp"

#include <algorithm>
#include <cmath>

namespace grasplab::sim {

int TableGeometry::section_at(double x, double y) const {
  if (!over_table(x, y)) return -1;
  const int row = std::min(rows - 1, static_cast<int>((x - x_near) / (x_far - x_near) * rows));
  const int col =
      std::min(columns - 1, static_cast<int>((y - y_right) / (y_left - y_right) * columns));
  return row * columns + col;
}

void TableGeometry::section_bounds(int k, Eigen::Vector2d& min, Eigen::Vector2d& max) const {
  const int row = k / columns, col = k % columns;
  const double dx = (x_far - x_near) / rows, dy = (y_left - y_right) / columns;
  min = {x_near + row * dx, y_right + col * dy};
  max = {x_near + (row + 1) * dx, y_right + (col + 1) * dy};
}

}  // namespace grasplab::sim
