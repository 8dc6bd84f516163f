// sensor.yaml (OpenCV FileStorage YAML): a model that parses is written back to YAML that parses, and maps
// a pixel of its image to the laser plane and back without crashing.

#include "calib/sensor_model.hpp"
#include "tests/fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using handeye::fuzz::check;
  const std::string text(handeye::fuzz::text(data, size));
  const auto model = handeye::SensorModel::parse_yaml(text, "sensor.yaml");
  if (!model) return 0;
  check(model->image_width > 0 && model->image_height > 0, "the image has a size");
  check(handeye::SensorModel::parse_yaml(model->to_yaml(), "written").has_value(),
        "to_yaml() of a parsed model parses");
  const Eigen::Vector2d centre(model->image_width / 2.0, model->image_height / 2.0);
  if (const auto p = model->laser_point(centre)) (void)model->pixel_of(*p);
  return 0;
}
