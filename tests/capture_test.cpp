// The capture pipeline on rendered images of the default simulated world, against the renderer's truth.

#include <gtest/gtest.h>

#include <numbers>

#include "calib/capture.hpp"
#include "calib/conic.hpp"
#include "calib/pose_plan.hpp"
#include "calib/scene_render.hpp"
#include "calib/sim_world.hpp"

namespace handeye {
namespace {

class CaptureTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    world_ = new SimWorld(default_sim_world());
    renderer_ = new SceneRenderer(world_->sensor);
  }
  static void TearDownTestSuite() {
    delete renderer_;
    delete world_;
  }

  static SimCapture render(const Eigen::Isometry3d& T_base_flange, std::uint64_t seed) {
    return render_capture(*world_, *renderer_, T_base_flange, seed);
  }

  static std::vector<PlannedPose> plan(int n = 18) {
    PosePlanOptions o;
    o.poses = n;
    return plan_poses(world_->T_base_target, world_->T_flange_sensor, world_->target, o, &world_->sensor);
  }

  static SimWorld* world_;
  static SceneRenderer* renderer_;
};

SimWorld* CaptureTest::world_ = nullptr;
SceneRenderer* CaptureTest::renderer_ = nullptr;

TEST_F(CaptureTest, RecoversTheTrueCentre) {
  const CapturePipeline pipeline(world_->sensor, world_->target, {});
  const auto poses = plan(6);
  for (size_t i = 0; i < poses.size(); ++i) {
    const SimCapture r = render(poses[i].flange.to_isometry(), 100 + 2 * i);
    const CaptureMeasurement m = pipeline.measure(r.laser_on, r.laser_off);
    ASSERT_TRUE(m.accepted) << i << ": " << m.reason;
    const double err = (m.p_sensor - r.p_sensor).norm();
    const double naive = (m.ellipse_p_sensor - r.p_sensor).norm();
    std::printf("pose %zu: p_true (%.3f %.3f %.3f) err %.4f mm  centre px err %.3f  ellipse offset %.1f px  naive err %.3f mm  edge rms %.3f px  edges %d stripe %d\n",
                i, r.p_sensor.x(), r.p_sensor.y(), r.p_sensor.z(), err,
                (m.centre_px - r.centre_px).norm(), (m.ellipse_centre_px - r.centre_px).norm(), naive,
                m.edge_rms_px, m.edge_points, m.stripe_points);
    EXPECT_LT(err, 0.05);
  }
}

}  // namespace
}  // namespace handeye
