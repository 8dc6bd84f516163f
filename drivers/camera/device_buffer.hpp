#pragma once
// What every camera driver does with a buffer the device filled: see the image in it (or find that it
// holds less than a whole image: an incomplete frame, for the driver to retry), then copy the image out
// before the buffer goes back to the device, and stamp it with the time the driver received it.

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>

#include "drivers/camera.hpp"

namespace handeye {

// A view (no copy) of the width x height image of OpenCV `type` in the `size` bytes at `data`, rows
// `stride` bytes apart (0: packed); nothing when the bytes do not hold all of it.
std::optional<cv::Mat> image_in_buffer(const void* data, std::size_t size, int width, int height, int type,
                                       std::size_t stride = 0);

// A Frame of `image` (CV_8UC1 or CV_16UC1, owning its pixels: clone a view of a device buffer first),
// stamped now.
Frame received_frame(cv::Mat image, std::uint64_t frame_id);

}  // namespace handeye
