#pragma once
// The simulated robot as a real arm errs (DESIGN.md 13): a commanded flange pose is reached by the
// NOMINAL model's inverse kinematics; the flange stands where the TRUE model puts those joints, off by
// the repeatability besides; the controller reports the nominal model's forward kinematics of the
// joints. So the reported pose differs from where the flange is by the arm's kinematic error (0.2 to
// 2 mm, changing with the joints), not only by its repeatability.

#include <Eigen/Geometry>
#include <cstdint>
#include <random>

#include "calib/robot_model.hpp"
#include "core/epson_pose.hpp"
#include "core/error.hpp"
#include "core/joints.hpp"

namespace handeye {

// A 900 mm-reach arm with a spherical wrist: 320 mm shoulder height, 100 mm shoulder offset, 400 mm upper
// arm and forearm, 65 mm wrist to flange. The paper's C3 (600 mm: 250 mm upper arm and forearm) does not
// reach this cell's plans: with the 330 mm sensor, the sensor calibration's turns swing the flange up to
// 460 mm from its taught pose, to 670 mm from the base's axis.
RobotModel default_arm_model();

// The standard deviation of each DH parameter's error ([robot_errors] of the world file). The defaults
// put 16 new circle poses, measured with the true X and the reported poses, at K of about 0.2 mm, the
// paper's 0.21 (tests/sim_arm_test.cpp measures it).
struct ArmErrors {
  double theta_deg = 0.03;  // joint zero offsets
  double length_mm = 0.18;  // a and d
  double alpha_deg = 0.03;  // twists
  std::uint64_t seed = 1;
  bool ideal = false;  // the true model is the nominal one: the robot errs by its repeatability only
};

// The nominal model with the DH parameters of J1..J5 off by Gaussian errors of the given sizes (J6's are
// X's).
RobotModel erring_model(const RobotModel& nominal, const ArmErrors& errors);

// Where a move left the arm.
struct ArmPose {
  Joints joints{};
  Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();  // where it stands: the camera's view
  EpsonPose reported;                                        // what the controller reports
};

class SimArm {
 public:
  // noise_mm, noise_deg: the repeatability (per axis, at each arrival); seed: its draws.
  SimArm(RobotModel nominal, RobotModel truth, double noise_mm, double noise_deg, std::uint64_t seed);

  // A move to a commanded flange pose from the joints `from` (the solution nearest them); unavailable
  // when no joints reach it.
  Result<ArmPose> reach(const EpsonPose& commanded, const Joints& from);
  // The arm at rest at joints q (no repeatability draw): its starting pose.
  ArmPose at(const Joints& q) const;
  // Joints of the nominal model that reach `commanded` from a configuration of the paper's cell (elbow
  // up, flange down, the arm towards +y): where the arm stands at power-on.
  Result<Joints> home_joints(const EpsonPose& commanded) const;

  const RobotModel& nominal() const { return nominal_; }
  const RobotModel& truth() const { return truth_; }

 private:
  RobotModel nominal_, truth_;
  double noise_mm_, noise_deg_;
  std::mt19937_64 rng_;
};

}  // namespace handeye
