#pragma once
// A test suite over the default simulated world and one renderer for it, made once per suite (the
// renderer's pixel rays take about a second).

#include <gtest/gtest.h>

#include "sim/scene_render.hpp"
#include "sim/sim_world.hpp"

namespace handeye {

class RenderedWorldTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    world_ = new SimWorld(default_sim_world());
    renderer_ = new SceneRenderer(world_->sensor);
  }
  static void TearDownTestSuite() {
    delete renderer_;
    delete world_;
  }

  static inline SimWorld* world_ = nullptr;
  static inline SceneRenderer* renderer_ = nullptr;
};

}  // namespace handeye
