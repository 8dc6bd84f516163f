#include "io/dataset_io.hpp"

#include "calib/verify.hpp"

#include <fmt/format.h>

#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cstdint>

#include "calib/run_target.hpp"
#include "io/files.hpp"

namespace handeye {
namespace {

// The largest image decoded. The cameras of a line sensor have 0.3 to 25 megapixels; a header that claims
// more is a broken or hostile file, and decoding it would take gigabytes (a 60000 x 60000 PNG of a few
// bytes asks OpenCV for 3.6 GB, and OpenCV throws on it).
constexpr std::uint64_t kMaxImagePixels = 64u << 20;
// The largest image file read: the largest image, 16-bit and stored uncompressed, with room for the rest.
constexpr std::uintmax_t kMaxImageFileBytes = std::uintmax_t{160} << 20;

// A PNG's size from its header (signature, then IHDR: width and height, 4 bytes big-endian each), before
// anything is decoded; nullopt when the bytes do not start as a PNG does.
std::optional<std::pair<std::uint32_t, std::uint32_t>> png_size(std::string_view bytes) {
  constexpr std::string_view kSignature = "\x89PNG\r\n\x1a\n";
  if (bytes.size() < 24 || !bytes.starts_with(kSignature) || bytes.substr(12, 4) != "IHDR")
    return std::nullopt;
  const auto be32 = [&](size_t at) {
    std::uint32_t v = 0;
    for (size_t i = 0; i < 4; ++i) v = v << 8 | static_cast<unsigned char>(bytes[at + i]);
    return v;
  };
  return std::pair{be32(16), be32(20)};
}

}  // namespace

Result<LoadedDataset> load_dataset(const std::filesystem::path& dir) {
  if (!std::filesystem::is_directory(dir))
    return fail(ErrorKind::io, fmt::format("{}: not a directory", dir.string()));
  const std::filesystem::path index_path = dir / "dataset.json";
  auto text = read_text_file(index_path);
  if (!text) return std::unexpected(text.error());
  auto index = parse_dataset_json(*text, index_path.string());
  if (!index) return std::unexpected(index.error());
  if (auto ok = check_robot_model(*index, index_path.string()); !ok) return std::unexpected(ok.error());
  if (index->sensor.empty()) return LoadedDataset{dir, std::move(*index), SensorModel{}};  // a chessboard's
  const std::filesystem::path sensor_path = dir / index->sensor;
  auto sensor_text = read_text_file(sensor_path);
  if (!sensor_text) return std::unexpected(sensor_text.error());
  auto sensor = SensorModel::parse_yaml(*sensor_text, sensor_path.string());
  if (!sensor) return std::unexpected(sensor.error());
  return LoadedDataset{dir, std::move(*index), std::move(*sensor)};
}

Result<cv::Mat> load_image(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path))
    return fail(ErrorKind::io, fmt::format("{}: no such image", path.string()));
  auto bytes = read_file(path, kMaxImageFileBytes);
  if (!bytes) return std::unexpected(bytes.error());
  const auto size = png_size(*bytes);
  if (!size) return fail(ErrorKind::invalid, fmt::format("{}: not a PNG image", path.string()));
  if (std::uint64_t{size->first} * size->second > kMaxImagePixels)
    return fail(ErrorKind::invalid,
                fmt::format("{}: a {}x{} image; at most {} megapixels are read", path.string(), size->first,
                            size->second, kMaxImagePixels >> 20));
  cv::Mat image;
  try {  // what libpng finds past the header
    image =
        cv::imdecode(cv::Mat(1, static_cast<int>(bytes->size()), CV_8U, bytes->data()), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return fail(ErrorKind::invalid, fmt::format("{}: not a readable image ({})", path.string(), e.err));
  }
  if (image.empty()) return fail(ErrorKind::invalid, fmt::format("{}: not a readable image", path.string()));
  if (image.channels() != 1 || (image.depth() != CV_8U && image.depth() != CV_16U))
    return fail(ErrorKind::invalid,
                fmt::format("{}: {} channel(s) of depth {}; expected 8- or 16-bit grayscale", path.string(),
                            image.channels(),
                            image.depth() == CV_8U    ? 8
                            : image.depth() == CV_16U ? 16
                                                      : 0));
  return image;
}

Result<void> write_image(const std::filesystem::path& path, const cv::Mat& image) {
  std::vector<uchar> png;
  if (!cv::imencode(".png", image, png))
    return fail(ErrorKind::invalid, fmt::format("{}: cannot encode PNG", path.string()));
  return write_file_atomic(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

Result<void> write_dataset_index(const std::filesystem::path& dir, const Dataset& index,
                                 const SensorModel& sensor) {
  if (!index.sensor.empty())
    if (auto ok = write_file_atomic(dir / index.sensor, sensor.to_yaml()); !ok) return ok;
  return write_file_atomic(dir / "dataset.json", dataset_json(index));
}

void each_capture(const LoadedDataset& ds, const CaptureUse& use, const UnreadableCapture& unreadable,
                  const std::function<void(int, int)>& progress) {
  const int n = static_cast<int>(ds.index.captures.size());
  for (int i = 0; i < n; ++i) {
    const DatasetCapture& c = ds.index.captures[i];
    auto on = load_image(ds.dir / c.laser_on);
    auto off = on ? load_image(ds.dir / c.laser_off) : std::unexpected(on.error());
    if (off)
      use(c, std::move(*on), std::move(*off));
    else
      unreadable(c, off.error());
    if (progress) progress(i + 1, n);
  }
}

Result<std::vector<SensorView>> load_sensor_views(const LoadedDataset& ds,
                                                  const std::function<void(int, int)>& progress) {
  if (!ds.index.chessboard)
    return fail(ErrorKind::invalid,
                fmt::format("{}: the target is not a chessboard: a sensor calibration needs target kind "
                            "\"chessboard\" (DESIGN.md 9)",
                            (ds.dir / "dataset.json").string()));
  std::vector<SensorView> views;
  std::optional<Error> first_unreadable;
  each_capture(
      ds,
      [&](const DatasetCapture& c, cv::Mat on, cv::Mat off) {
        views.push_back({c.id, std::move(on), std::move(off), c.pose});
      },
      [&](const DatasetCapture&, const Error& why) {
        if (!first_unreadable) first_unreadable = why;
      },
      progress);
  if (first_unreadable) return std::unexpected(*first_unreadable);
  return views;
}

Result<DatasetMeasurement> measure_dataset(const LoadedDataset& ds, const CaptureOptions& options,
                                           const std::function<void(int, int)>& progress) {
  auto pipeline = fixed_point_pipeline(ds.sensor, ds.index, options, (ds.dir / "dataset.json").string());
  if (!pipeline) return std::unexpected(pipeline.error());
  DatasetMeasurement out;
  each_capture(
      ds,
      [&](const DatasetCapture& c, cv::Mat on, cv::Mat off) {
        CaptureMeasurement m = (*pipeline)->measure(on, off);
        if (m.accepted()) out.observations.push_back({c.id, c.pose, m.p_sensor, 0, c.joints});
        out.captures.push_back(std::move(m));
      },
      [&](const DatasetCapture&, const Error& why) {
        out.captures.push_back(CaptureMeasurement{}.reject(Rejection::bad_image, why.message));
      },
      progress);
  return out;
}

Result<GaugeDatasetMeasurement> measure_gauge_dataset(const LoadedDataset& ds, const SawtoothOptions& options,
                                                      const Eigen::Isometry3d& X,
                                                      const std::function<void(int, int)>& progress) {
  if (!ds.index.sawtooth)
    return fail(
        ErrorKind::invalid,
        fmt::format("{}: the target is not a sawtooth gauge: a measurement needs target kind \"sawtooth\"",
                    (ds.dir / "dataset.json").string()));
  const SawtoothPipeline pipeline(ds.sensor, *ds.index.sawtooth, options);
  GaugeDatasetMeasurement out;
  each_capture(
      ds,
      [&](const DatasetCapture& c, cv::Mat on, cv::Mat) {
        CrestMeasurement m = pipeline.measure(on);
        const Eigen::Isometry3d T_base_sensor = c.pose.to_isometry() * X;
        const int index = static_cast<int>(out.captures.size());
        for (const Eigen::Vector2d& q : m.profile)
          out.cloud.push_back({T_base_sensor * Eigen::Vector3d(q.x(), 0.0, q.y()), index});
        if (m.accepted()) out.observations.push_back({c.id, T_base_sensor * m.p_sensor});
        out.captures.push_back(std::move(m));
      },
      [&](const DatasetCapture&, const Error& why) {
        out.captures.push_back(CrestMeasurement{}.reject(CrestRejection::bad_image, why.message));
      },
      progress);
  return out;
}

Result<RobotModel> read_robot_model(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  return parse_robot_model(*text, path.string());
}

Result<void> use_robot_model(LoadedDataset& ds, const RobotModel& model, std::string_view model_source) {
  for (DatasetCapture& c : ds.index.captures) {
    if (!c.joints)
      return fail(ErrorKind::invalid,
                  fmt::format("{}: capture '{}' has no joints: its pose cannot come from {}",
                              (ds.dir / "dataset.json").string(), c.id, model_source));
    c.pose = EpsonPose::from_isometry(model.flange(*c.joints));
  }
  ds.index.robot_model = model;
  ds.index.robot_model_corrected = true;
  return {};
}

Result<LoadedDataset> load_dataset(const std::filesystem::path& dir,
                                   const std::filesystem::path& robot_model) {
  auto dataset = load_dataset(dir);
  if (!dataset || robot_model.empty()) return dataset;
  auto model = read_robot_model(robot_model);
  if (!model) return std::unexpected(model.error());
  if (auto ok = use_robot_model(*dataset, *model, robot_model.string()); !ok)
    return std::unexpected(ok.error());
  return dataset;
}

Result<Eigen::Isometry3d> read_truth(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  return parse_T_flange_sensor(*text, path.string());
}

}  // namespace handeye
