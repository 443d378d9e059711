// The table in front of the robot and its six marked sections (2 rows x 3
// columns), in base_link. Row 0 is the row nearer the robot; column 0 is on
// the robot's right (negative y). Section k = row * 3 + column, 0..5.
#pragma once

#include <Eigen/Core>

namespace grasplab::sim {

struct TableGeometry {
  double x_near = 0.30;   // m, edge facing the robot (over the front of the base)
  double x_far = 0.90;    // m
  double y_right = -0.55; // m
  double y_left = 0.55;   // m
  double top_z = 0.70;    // m, height of the table top surface
  double thickness = 0.04;
  int rows = 2;
  int columns = 3;

  int section_count() const { return rows * columns; }
  // True when (x, y) lies over the table top.
  bool over_table(double x, double y) const {
    return x >= x_near && x <= x_far && y >= y_right && y <= y_left;
  }
  // Section containing (x, y), or -1 when off the table.
  int section_at(double x, double y) const;
  // Bounds of section k: min corner (x, y) and max corner (x, y).
  void section_bounds(int k, Eigen::Vector2d& min, Eigen::Vector2d& max) const;
};

}  // namespace grasplab::sim
