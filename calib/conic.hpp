#pragma once
// Conics (x^T C x = 0, x homogeneous) and the projective facts the circle target rests on:
// - a circle's image is a conic; the image of the circle's centre is not the conic's centre but the pole
//   of the plane's vanishing line, c = C^-1 l (with normalised coordinates, l = n, the plane normal);
// - the cone through a conic has two families of circular sections; their normals follow from its
//   eigenvalues.

#include <Eigen/Core>
#include <array>
#include <optional>
#include <vector>

namespace handeye {

// Direct least-squares ellipse fit (Fitzgibbon et al., in the numerically stable form of Halir and
// Flusser), with the points normalised first. The result is scaled to unit Frobenius norm.
// nullopt with fewer than 6 points or when the points admit no ellipse.
std::optional<Eigen::Matrix3d> fit_ellipse(const std::vector<Eigen::Vector2d>& points);

// First-order (Sampson) distance of a point from a conic, in the units of the points.
double sampson_distance(const Eigen::Matrix3d& C, const Eigen::Vector2d& p);

// The conic's centre (of an ellipse).
Eigen::Vector2d conic_centre(const Eigen::Matrix3d& C);

// `n` points along an ellipse, evenly spaced in its parameter (none when C is not a real ellipse): the
// conic drawn (the live view's overlay).
std::vector<Eigen::Vector2d> ellipse_points(const Eigen::Matrix3d& C, int n);

// Pole of a line with respect to the conic, dehomogenised.
Eigen::Vector2d pole(const Eigen::Matrix3d& C, const Eigen::Vector3d& line);

// The two unit normals (camera frame) of planes that cut the cone through a conic given in normalised
// image coordinates in a circle. They coincide for a frontal view.
std::array<Eigen::Vector3d, 2> circle_plane_normals(const Eigen::Matrix3d& C_normalised);

}  // namespace handeye
