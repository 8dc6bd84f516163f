#include "drivers/camera/device_buffer.hpp"

#include <cassert>
#include <chrono>

namespace handeye {

std::optional<cv::Mat> image_in_buffer(const void* data, std::size_t size, int width, int height, int type,
                                       std::size_t stride) {
  const std::size_t row = static_cast<std::size_t>(width) * CV_ELEM_SIZE(type);
  if (stride == 0) stride = row;
  if (width <= 0 || height <= 0 || stride < row) return std::nullopt;
  // The last row needs no padding after it.
  if (size < stride * (static_cast<std::size_t>(height) - 1) + row) return std::nullopt;
  return cv::Mat(height, width, type, const_cast<void*>(data), stride);
}

Frame received_frame(cv::Mat image, std::uint64_t frame_id) {
  assert(image.type() == CV_8UC1 || image.type() == CV_16UC1);
  const PixelFormat format = image.type() == CV_8UC1 ? PixelFormat::mono8 : PixelFormat::mono16;
  return {.image = std::move(image),
          .format = format,
          .timestamp = std::chrono::system_clock::now(),
          .frame_id = frame_id};
}

}  // namespace handeye
