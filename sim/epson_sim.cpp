#include "sim/epson_sim.hpp"

#include <fmt/format.h>

#include <asio.hpp>
#include <cmath>
#include <mutex>
#include <numbers>
#include <random>
#include <set>
#include <thread>
#include <utility>
#include <vector>

#include "calib/parse_number.hpp"
#include "sim/sim_world.hpp"

namespace handeye {
namespace {

using asio::ip::tcp;

std::vector<std::string> split(const std::string& s, char separator) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t end = s.find(separator, start);
    out.push_back(s.substr(start, end - start));
    if (end == std::string::npos) return out;
    start = end + 1;
  }
}

bool parse_pose(const std::vector<std::string>& t, size_t first, EpsonPose& p) {
  if (t.size() != first + 6) return false;
  double v[6];
  for (int i = 0; i < 6; ++i) {
    const std::optional<double> x = parse_number<double>(t[first + i]);
    if (!x) return false;
    v[i] = *x;
  }
  p = EpsonPose{v[0], v[1], v[2], v[3], v[4], v[5]};
  return true;
}

}  // namespace

struct EpsonSim::Impl {
  EpsonSimOptions options;
  asio::io_context io;
  tcp::acceptor remote_acceptor{io};
  tcp::acceptor server_acceptor{io};
  std::uint16_t server_port = 0;
  std::set<std::shared_ptr<tcp::socket>> sockets;  // to drop them on request
  std::shared_ptr<tcp::socket> remote_client;      // the one Remote Ethernet client
  std::thread thread;

  mutable std::mutex mutex;  // guards what the public members touch
  EpsonPose pose;
  int moves = 0;
  bool estop = false;
  int controller_error = 0;
  bool motors = false;
  bool running = false;
  bool remote_busy = false;  // Remote Ethernet takes one client
  int remote_timeouts = 0;   // clients closed for silence
  std::chrono::milliseconds delay{0};
  std::string fail_move;
  std::mt19937_64 rng;

  explicit Impl(EpsonSimOptions o) : options(std::move(o)), pose(options.start), rng(options.seed) {
    const auto loopback = asio::ip::make_address("127.0.0.1");
    remote_acceptor = tcp::acceptor(io, {loopback, options.remote_port});
    server_acceptor = tcp::acceptor(io, {loopback, options.server_port});
    server_port = server_acceptor.local_endpoint().port();
    server_acceptor.close();  // open only while the program runs, as on the controller
    accept_remote();
    thread = std::thread([this] { io.run(); });
  }

  ~Impl() {
    io.stop();
    thread.join();
  }

  // Replies after the configured delay, then reads the next request.
  template <typename Next>
  void reply(std::shared_ptr<tcp::socket> s, std::string text, Next next) {
    auto out = std::make_shared<std::string>(text + "\r\n");
    auto timer = std::make_shared<asio::steady_timer>(io, delay_now());
    timer->async_wait([this, s, out, timer, next](const asio::error_code&) {
      asio::async_write(*s, asio::buffer(*out), [s, out, next](const asio::error_code& ec, size_t) {
        if (!ec) next();
      });
    });
  }

  std::chrono::milliseconds delay_now() {
    std::lock_guard lock(mutex);
    return delay;
  }

  template <typename Handler>
  void read_line(std::shared_ptr<tcp::socket> s, std::shared_ptr<asio::streambuf> buf, Handler handler) {
    asio::async_read_until(*s, *buf, "\r\n", [this, s, buf, handler](const asio::error_code& ec, size_t n) {
      if (ec) {
        forget(s);
        return;
      }
      std::string line(asio::buffers_begin(buf->data()), asio::buffers_begin(buf->data()) + n - 2);
      buf->consume(n);
      handler(line);
    });
  }

  void forget(const std::shared_ptr<tcp::socket>& s) {
    sockets.erase(s);
    if (s == remote_client) {
      remote_client.reset();
      std::lock_guard lock(mutex);
      remote_busy = false;
    }
  }

  // --- Remote Ethernet ---------------------------------------------------------------------------------

  void accept_remote() {
    remote_acceptor.async_accept([this](const asio::error_code& ec, tcp::socket socket) {
      if (ec) return;
      auto s = std::make_shared<tcp::socket>(std::move(socket));
      bool busy;
      {
        std::lock_guard lock(mutex);
        busy = remote_busy;
        remote_busy = true;
      }
      if (busy) {
        s->close();  // one client at a time, like the controller
      } else {
        sockets.insert(s);
        remote_client = s;
        auto logged_in = std::make_shared<bool>(false);
        remote_session(s, std::make_shared<asio::streambuf>(), logged_in);
      }
      accept_remote();
    });
  }

  // The controller's Remote Ethernet timeout (Setup > Remote > Ethernet): a client silent for longer is
  // closed, and the tasks it started are stopped.
  void watch_silence(const std::shared_ptr<tcp::socket>& s,
                     const std::shared_ptr<asio::steady_timer>& timer) {
    if (options.remote_timeout.count() <= 0) return;
    timer->expires_after(options.remote_timeout);
    timer->async_wait([this, s, timer](const asio::error_code& ec) {
      if (ec || !s->is_open()) return;  // a line came in time, or the client went
      asio::error_code ignored;
      s->close(ignored);
      forget(s);
      {
        std::lock_guard lock(mutex);
        running = false;
        ++remote_timeouts;
      }
      close_server();
    });
  }

  void remote_session(std::shared_ptr<tcp::socket> s, std::shared_ptr<asio::streambuf> buf,
                      std::shared_ptr<bool> logged_in,
                      std::shared_ptr<asio::steady_timer> silence = nullptr) {
    if (!silence) silence = std::make_shared<asio::steady_timer>(io);
    watch_silence(s, silence);
    read_line(s, buf, [this, s, buf, logged_in, silence](const std::string& line) {
      silence->cancel();
      reply(s, remote_command(line, *logged_in),
            [this, s, buf, logged_in, silence] { remote_session(s, buf, logged_in, silence); });
    });
  }

  std::string remote_command(const std::string& line, bool& logged_in) {
    if (line.empty() || line[0] != '$') return fmt::format("!{},10", line);
    const std::vector<std::string> t = split(line.substr(1), ',');
    const std::string& cmd = t[0];
    auto refuse = [&](int code) { return fmt::format("!{},{}", cmd, code); };
    if (cmd == "Login") {
      if ((t.size() > 1 ? t[1] : "") != options.password) return refuse(13);
      logged_in = true;
      return "#Login,0";
    }
    if (!logged_in) return refuse(11);
    std::lock_guard lock(mutex);
    if (cmd == "GetStatus") {
      // Test Teach Auto Warning SError Safeguard EStop Error Paused Running Ready
      const bool ready = !estop && controller_error == 0 && !running;
      return fmt::format("#GetStatus,001000{}{}0{}{},{:04d}", estop ? 1 : 0, controller_error ? 1 : 0,
                         running ? 1 : 0, ready ? 1 : 0, controller_error);
    }
    if (cmd == "Reset") {
      if (estop) return refuse(20);
      controller_error = 0;
      return "#Reset,0";
    }
    if (cmd == "SetMotorsOn" || cmd == "SetMotorsOff") {
      if (estop || controller_error) return refuse(20);
      motors = cmd == "SetMotorsOn";
      return fmt::format("#{},0", cmd);
    }
    if (cmd == "Start") {
      if (t.size() != 2) return refuse(12);
      if (running) return refuse(21);
      if (estop || controller_error) return refuse(20);
      running = true;
      asio::post(io, [this] { open_server(); });
      return "#Start,0";
    }
    if (cmd == "Stop") {
      running = false;
      asio::post(io, [this] { close_server(); });
      return "#Stop,0";
    }
    if (cmd == "Execute") return running ? refuse(21) : "#Execute,0";
    return refuse(11);
  }

  // --- the pose server (handeye_server.prg) ------------------------------------------------------------

  void open_server() {
    asio::error_code ec;
    server_acceptor.open(tcp::v4(), ec);
    server_acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
    server_acceptor.bind({asio::ip::make_address("127.0.0.1"), server_port}, ec);
    server_acceptor.listen(asio::socket_base::max_listen_connections, ec);
    accept_server();
  }

  void close_server() {
    asio::error_code ec;
    server_acceptor.close(ec);
    for (auto it = sockets.begin(); it != sockets.end();) {
      if ((*it)->local_endpoint(ec).port() == server_port) {
        (*it)->close(ec);
        it = sockets.erase(it);
      } else {
        ++it;
      }
    }
  }

  void accept_server() {
    server_acceptor.async_accept([this](const asio::error_code& ec, tcp::socket socket) {
      if (ec) return;
      auto s = std::make_shared<tcp::socket>(std::move(socket));
      sockets.insert(s);
      server_session(s, std::make_shared<asio::streambuf>());
      accept_server();
    });
  }

  void server_session(std::shared_ptr<tcp::socket> s, std::shared_ptr<asio::streambuf> buf) {
    read_line(s, buf, [this, s, buf](const std::string& line) {
      auto next = [this, s, buf] { server_session(s, buf); };
      const std::vector<std::string> t = split(line, ' ');
      if (t[0] == "POSE" && t.size() == 1) return reply(s, report_pose(), next);
      EpsonPose target;
      if (t[0] == "GO" && parse_pose(t, 1, target)) return go(s, target, next);
      reply(s, "ERR 12 unknown request", next);
    });
  }

  std::string report_pose() {
    std::lock_guard lock(mutex);
    const EpsonPose reported = EpsonPose::from_isometry(
        reported_pose(pose.to_isometry(), options.pose_noise_mm, options.pose_noise_deg, rng));
    return fmt::format("POSE {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f}", reported.x_mm, reported.y_mm,
                       reported.z_mm, reported.u_deg, reported.v_deg, reported.w_deg);
  }

  template <typename Next>
  void go(std::shared_ptr<tcp::socket> s, const EpsonPose& target, Next next) {
    std::chrono::milliseconds duration{0};
    std::string refusal;
    {
      std::lock_guard lock(mutex);
      if (estop)
        refusal = "ERR 4001 emergency stop";
      else if (!motors)
        refusal = "ERR 4002 motors are off";
      else if (!fail_move.empty())
        refusal = "ERR 4003 " + std::exchange(fail_move, {});
      const Eigen::Isometry3d a = pose.to_isometry(), b = target.to_isometry();
      const double mm = (b.translation() - a.translation()).norm();
      const double deg =
          Eigen::AngleAxisd(b.linear() * a.linear().transpose()).angle() * 180.0 / std::numbers::pi;
      duration = std::chrono::milliseconds(
          static_cast<int>(1000.0 * std::max(mm / options.speed_mm_s, deg / options.speed_deg_s)));
    }
    if (!refusal.empty()) return reply(s, refusal, next);
    auto timer = std::make_shared<asio::steady_timer>(io, duration);
    timer->async_wait([this, s, target, timer, next](const asio::error_code&) {
      {
        std::lock_guard lock(mutex);
        pose = target;
        ++moves;
      }
      if (options.on_arrival) options.on_arrival(target);
      reply(s, "OK", next);
    });
  }
};

EpsonSim::EpsonSim(EpsonSimOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
EpsonSim::~EpsonSim() = default;

std::uint16_t EpsonSim::remote_port() const {
  return impl_->remote_acceptor.local_endpoint().port();
}
std::uint16_t EpsonSim::server_port() const {
  return impl_->server_port;
}

EpsonPose EpsonSim::pose() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->pose;
}

void EpsonSim::set_pose(const EpsonPose& pose) {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->pose = pose;
  }
  if (impl_->options.on_arrival) impl_->options.on_arrival(pose);
}

int EpsonSim::moves() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->moves;
}

int EpsonSim::remote_timeouts() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->remote_timeouts;
}

void EpsonSim::set_estop(bool on) {
  std::lock_guard lock(impl_->mutex);
  impl_->estop = on;
}

void EpsonSim::set_error(int code) {
  std::lock_guard lock(impl_->mutex);
  impl_->controller_error = code;
}

void EpsonSim::set_reply_delay(std::chrono::milliseconds delay) {
  std::lock_guard lock(impl_->mutex);
  impl_->delay = delay;
}

void EpsonSim::drop_connections() {
  asio::post(impl_->io, [impl = impl_.get()] {
    asio::error_code ec;
    for (const auto& s : impl->sockets) s->close(ec);
    impl->sockets.clear();
    impl->remote_client.reset();
    std::lock_guard lock(impl->mutex);
    impl->remote_busy = false;
  });
}

void EpsonSim::fail_next_move(std::string message) {
  std::lock_guard lock(impl_->mutex);
  impl_->fail_move = std::move(message);
}

}  // namespace handeye
