#include "sim/epson_sim.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <asio.hpp>
#include <cassert>
#include <cctype>
#include <charconv>
#include <cmath>
#include <condition_variable>
#include <future>
#include <mutex>
#include <numbers>
#include <optional>
#include <random>
#include <set>
#include <thread>
#include <utility>
#include <vector>

#include "core/joints.hpp"
#include "core/parse_number.hpp"
#include "sim/sim_world.hpp"

namespace handeye {
namespace {

using asio::ip::tcp;
using std::chrono::milliseconds;
// Several sockets on one port (Linux): the held reservation and the listening acceptor.
using reuse_port = asio::detail::socket_option::boolean<SOL_SOCKET, SO_REUSEPORT>;

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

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

// The program's HeIsNumber: an optional leading '-', then digits with at most one '.', at least one digit.
// SPEL's Val() reads anything else as 0 or as far as it can ("1x" is 1), so the program checks the
// characters before it moves; "nan", "inf" and exponents are no numbers to it.
bool spel_number(std::string_view s) {
  if (s.starts_with('-')) s.remove_prefix(1);
  const auto digit = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; };
  const auto digits = std::count_if(s.begin(), s.end(), digit);
  const auto dots = std::count(s.begin(), s.end(), '.');
  return digits > 0 && dots <= 1 && static_cast<size_t>(digits + dots) == s.size();
}

// GO's fields as the program checks them: exactly six, each a number.
std::optional<EpsonPose> parse_go(const std::vector<std::string>& t) {
  if (t.size() != 7) return std::nullopt;
  double v[6];
  for (size_t i = 0; i < 6; ++i) {
    const std::optional<double> x = spel_number(t[i + 1]) ? parse_number<double>(t[i + 1]) : std::nullopt;
    if (!x) return std::nullopt;
    v[i] = *x;
  }
  return EpsonPose{v[0], v[1], v[2], v[3], v[4], v[5]};
}

// A Remote Ethernet request: "$Name[,arg[,arg...]]"; a comma inside double quotes does not split.
struct RemoteRequest {
  std::string name;  // as the client spelled it: replies echo it
  std::vector<std::string> args;
};

RemoteRequest parse_remote(std::string_view body) {
  RemoteRequest r;
  std::string field;
  bool quoted = false, in_args = false;
  for (char c : body) {
    if (c == '"') quoted = !quoted;
    if (c == ',' && !quoted) {
      (in_args ? r.args.push_back(field) : void(r.name = field));
      in_args = true;
      field.clear();
    } else {
      field += c;
    }
  }
  (in_args ? r.args.push_back(field) : void(r.name = field));
  return r;
}

// Each command's input acceptance conditions, as the Remote Ethernet reference lists them.
enum Need : unsigned {
  kLogin = 1u << 0,  // every command but Login needs a login first (error 11)
  kAuto = 1u << 1,   // Auto mode: Remote Ethernet is the control device, the pendant not in Teach
  kReady = 1u << 2,  // started, no task running
  kNoError = 1u << 3,
  kNoEStop = 1u << 4,
  kNoSafeguard = 1u << 5,
  kRunning = 1u << 6,
  kPaused = 1u << 7,  // the program paused (by $Pause, or by the safeguard opening during a move)
};
constexpr unsigned kMotion = kLogin | kAuto | kReady | kNoError | kNoEStop | kNoSafeguard;

constexpr int kIoBits = 1024;  // standard plus expansion I/O, and as many memory I/O bits

// "&HA5", "0xA5" or "165".
std::optional<int> parse_io_value(std::string_view s) {
  if (s.size() > 2 && (lower(s.substr(0, 2)) == "&h" || lower(s.substr(0, 2)) == "0x")) {
    int v = 0;
    const auto r = std::from_chars(s.data() + 2, s.data() + s.size(), v, 16);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
    return v;
  }
  return parse_number<int>(s);
}

}  // namespace

struct EpsonSim::Impl {
  struct Reply {
    Reply(std::string t, milliseconds a = milliseconds(0), std::optional<EpsonPose> to = std::nullopt)
        : text(std::move(t)), after(a), arrive(to) {}
    std::string text;
    milliseconds after;               // besides the configured reply delay
    std::optional<EpsonPose> arrive;  // a move (Home) that ends when the reply goes
  };
  using Handler = Reply (Impl::*)(const RemoteRequest&);
  struct Command {
    std::string_view name;  // canonical spelling; matched without case
    unsigned needs;
    size_t min_args, max_args;
    Handler run;
  };

  EpsonSimOptions options;
  asio::io_context io;
  tcp::acceptor remote_acceptor{io};
  tcp::acceptor server_acceptor{io};
  // The pose server's port, held (bound, never listening) while the program does not run: a controller's
  // port is its own, but a free port the sim let go of could become another socket's on this host (the
  // daemon's own listener, or a connection's local port), and the daemon's robot would then reach that.
  tcp::acceptor server_port_held{io};
  std::uint16_t server_port = 0;
  std::set<std::shared_ptr<tcp::socket>> sockets;  // to drop them on request
  std::shared_ptr<tcp::socket> remote_client;      // the one Remote Ethernet client
  std::shared_ptr<tcp::socket> server_client;      // the pose server's one client
  std::thread thread;

  mutable std::mutex mutex;                 // guards what the public members touch
  mutable std::condition_variable changed;  // server_clients or listening changed
  SimArm arm;
  ArmPose arm_pose;  // where the arm stands
  int moves = 0;
  bool estop = false, safeguard = false, teach = false, motors = false, running = false, paused = false;
  int controller_error = 0;
  int login_refusal = 0;
  bool remote_busy = false;  // Remote Ethernet takes one client
  int remote_timeouts = 0;   // clients closed for silence
  int server_clients = 0;
  int remote_refusals = 0;       // clients closed at once while a session was held
  bool listening = false;        // the pose server's WaitNet
  bool moving = false;           // a GO's move is under way
  int program_run = 0;           // one more each time the program ends: what an earlier run started is void
  std::function<void()> parked;  // what the paused program does when it continues
  std::optional<milliseconds> safeguard_next_move;  // open_safeguard_during_next_move()
  std::vector<bool> io_bits = std::vector<bool>(kIoBits), mem_bits = std::vector<bool>(kIoBits);
  milliseconds delay{0};
  std::string fail_move;

  explicit Impl(EpsonSimOptions o)
      : options(std::move(o)),
        arm(options.nominal, options.truth, options.pose_noise_mm, options.pose_noise_deg, options.seed),
        arm_pose(power_on(arm, options.start)),
        teach(options.teach_mode),
        delay(options.reply_delay) {
    const auto loopback = asio::ip::make_address("127.0.0.1");
    remote_acceptor = tcp::acceptor(io, {loopback, options.remote_port});
    server_port_held.open(tcp::v4());
    server_port_held.set_option(reuse_port(true));
    server_port_held.bind({loopback, options.server_port});
    server_port = server_port_held.local_endpoint().port();  // the acceptor opens only while the program runs
    accept_remote();
    thread = std::thread([this] { io.run(); });
  }

  ~Impl() {
    io.stop();
    thread.join();
  }

  // Replies after the configured delay (and `after`), then reads the next request.
  template <typename Next>
  void reply(std::shared_ptr<tcp::socket> s, Reply r, const std::string& terminator, Next next) {
    auto out = std::make_shared<std::string>(r.text + terminator);
    auto timer = std::make_shared<asio::steady_timer>(io, delay_now() + r.after);
    timer->async_wait([this, s, out, timer, next, arrive = r.arrive](const asio::error_code&) {
      if (arrive) arrived(*arrive);
      // A reply to a client that has gone fails (the program's Print): as when its read fails.
      asio::async_write(*s, asio::buffer(*out), [this, s, out, next](const asio::error_code& ec, size_t) {
        ec ? forget(s) : next();
      });
    });
  }

  milliseconds delay_now() {
    std::lock_guard lock(mutex);
    return delay;
  }

  template <typename Handler>
  void read_line(std::shared_ptr<tcp::socket> s, std::shared_ptr<asio::streambuf> buf,
                 const std::string& terminator, Handler handler) {
    asio::async_read_until(
        *s, *buf, terminator,
        [this, s, buf, handler, n_end = terminator.size()](const asio::error_code& ec, size_t n) {
          if (ec) {
            forget(s);
            return;
          }
          std::string line(asio::buffers_begin(buf->data()), asio::buffers_begin(buf->data()) + n - n_end);
          buf->consume(n);
          handler(line);
        });
  }

  void forget(const std::shared_ptr<tcp::socket>& s) {
    sockets.erase(s);
    if (s == remote_client) {  // the controller sees the close a little later: the session is held till then
      remote_client.reset();
      after(options.session_hold, [this] {
        std::lock_guard lock(mutex);
        remote_busy = false;
      });
    }
    if (s == server_client) {  // the program's Line Input fails: it closes the port and waits again
      server_client.reset();
      after(options.server_reopen, [this] { open_server(); });
    }
  }

  // Runs `f` on the simulator's thread `wait` from now (never once the simulator is going).
  void after(milliseconds wait, std::function<void()> f) {
    auto timer = std::make_shared<asio::steady_timer>(io, wait);
    timer->async_wait([timer, f = std::move(f)](const asio::error_code& ec) {
      if (!ec) f();
    });
  }

  static ArmPose power_on(const SimArm& arm, const EpsonPose& start) {
    auto q = arm.home_joints(start);
    if (!q) throw std::runtime_error("the simulated robot's start pose: " + q.error().message);
    ArmPose p = arm.at(*q);
    p.reported = start;
    return p;
  }

  // The arm moved to `target` (found reachable before it set off: move_refusal).
  void arrived(const EpsonPose& target) {
    Eigen::Isometry3d flange;
    {
      std::lock_guard lock(mutex);
      auto p = arm.reach(target, arm_pose.joints);
      assert(p && "move_refusal found the joints from where the arm stands");
      if (p) arm_pose = *p;
      flange = arm_pose.flange;
    }
    if (options.on_arrival) options.on_arrival(flange);
  }

  milliseconds move_time(const EpsonPose& from, const EpsonPose& to) const {
    const PoseDifference d = pose_difference(to.to_isometry(), from.to_isometry());
    return milliseconds(static_cast<int>(
        1000.0 * std::max(d.translation_mm / options.speed_mm_s, d.rotation_deg / options.speed_deg_s)));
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
        remote_refusals += busy ? 1 : 0;
      }
      if (busy) {
        s->close();  // one client at a time, like the controller
      } else {
        sockets.insert(s);
        remote_client = s;
        remote_session(s, std::make_shared<asio::streambuf>(), std::make_shared<bool>(false),
                       std::make_shared<asio::steady_timer>(io));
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
      std::lock_guard lock(mutex);
      end_program();
      ++remote_timeouts;
    });
  }

  void remote_session(std::shared_ptr<tcp::socket> s, std::shared_ptr<asio::streambuf> buf,
                      std::shared_ptr<bool> logged_in, std::shared_ptr<asio::steady_timer> silence) {
    watch_silence(s, silence);
    read_line(s, buf, options.terminator, [this, s, buf, logged_in, silence](const std::string& line) {
      silence->cancel();
      reply(s, remote_command(line, *logged_in), options.terminator,
            [this, s, buf, logged_in, silence] { remote_session(s, buf, logged_in, silence); });
    });
  }

  static const std::vector<Command>& commands() {
    static const std::vector<Command> table = {
        {"Login", 0, 0, 1, &Impl::login},
        {"Logout", kLogin, 0, 0, &Impl::logout},
        {"Start", kMotion, 1, 1, &Impl::start},
        {"Stop", kLogin | kAuto, 0, 1, &Impl::stop},
        {"Pause", kLogin | kAuto | kRunning, 0, 0, &Impl::pause},
        {"Continue", kLogin | kAuto | kPaused | kNoEStop | kNoSafeguard, 0, 0, &Impl::resume},
        {"Reset", kLogin | kAuto | kReady, 0, 1, &Impl::reset},
        {"SetMotorsOn", kLogin | kAuto | kReady | kNoEStop | kNoSafeguard, 1, 1, &Impl::motors_on},
        {"SetMotorsOff", kLogin | kAuto | kReady, 1, 1, &Impl::motors_off},
        {"SetCurRobot", kLogin | kAuto | kReady, 1, 1, &Impl::set_robot},
        {"GetCurRobot", kLogin, 0, 0, &Impl::get_robot},
        {"Home", kMotion, 1, 1, &Impl::home},
        {"GetIO", kLogin, 1, 1, &Impl::io_get},
        {"GetIOByte", kLogin, 1, 1, &Impl::io_get},
        {"GetIOWord", kLogin, 1, 1, &Impl::io_get},
        {"GetMemIO", kLogin, 1, 1, &Impl::io_get},
        {"GetMemIOByte", kLogin, 1, 1, &Impl::io_get},
        {"GetMemIOWord", kLogin, 1, 1, &Impl::io_get},
        {"SetIO", kLogin | kReady, 2, 2, &Impl::io_set},
        {"SetIOByte", kLogin | kReady, 2, 2, &Impl::io_set},
        {"SetIOWord", kLogin | kReady, 2, 2, &Impl::io_set},
        {"SetMemIO", kLogin | kReady, 2, 2, &Impl::io_set},
        {"SetMemIOByte", kLogin | kReady, 2, 2, &Impl::io_set},
        {"SetMemIOWord", kLogin | kReady, 2, 2, &Impl::io_set},
        {"GetVariable", kLogin, 1, 4, &Impl::get_variable},
        {"SetVariable", kLogin | kReady, 2, 3, &Impl::set_variable},
        {"GetStatus", kLogin, 0, 1, &Impl::get_status},
        {"Execute", kMotion, 1, 1, &Impl::execute},
        {"Abort", kLogin | kAuto, 0, 0, &Impl::abort},
        {"GetAlm", kLogin, 0, 0, &Impl::get_alarms},
        {"ResetAlm", kLogin | kAuto | kReady, 1, 1, &Impl::reset_alarm},
    };
    return table;
  }

  Reply remote_command(const std::string& line, bool& logged_in) {
    if (line.empty() || line[0] != '$') return {fmt::format("!{},10", line.substr(0, line.find(',')))};
    const RemoteRequest req = parse_remote(std::string_view(line).substr(1));
    const std::string key = lower(req.name);
    const auto& table = commands();
    const auto cmd =
        std::find_if(table.begin(), table.end(), [&](const Command& c) { return lower(c.name) == key; });
    if (cmd == table.end()) return refuse(req, 11);
    if ((cmd->needs & kLogin) && !logged_in) return refuse(req, 11);
    if (req.args.size() < cmd->min_args || req.args.size() > cmd->max_args) return refuse(req, 12);
    std::lock_guard lock(mutex);
    if (!accepts(cmd->needs)) return refuse(req, 20);
    Reply r = (this->*cmd->run)(req);
    if (r.text.starts_with('#') && (key == "login" || key == "logout")) logged_in = key == "login";
    return r;
  }

  // Ready, as the reference defines it: started, and no task executing (errors have flags of their own).
  bool ready() const { return !running && !paused; }

  bool accepts(unsigned needs) const {
    return !((needs & kAuto) && teach) && !((needs & kReady) && !ready()) &&
           !((needs & kNoError) && controller_error) && !((needs & kNoEStop) && estop) &&
           !((needs & kNoSafeguard) && safeguard) && !((needs & kRunning) && !running) &&
           !((needs & kPaused) && !paused);
  }

  static Reply refuse(const RemoteRequest& req, int code) { return {fmt::format("!{},{}", req.name, code)}; }
  static Reply done(const RemoteRequest& req) { return {fmt::format("#{},0", req.name)}; }
  static std::optional<int> number(const std::string& s) { return parse_number<int>(s); }

  Reply login(const RemoteRequest& req) {
    if (login_refusal) return refuse(req, login_refusal);
    if ((req.args.empty() ? "" : req.args[0]) != options.password) return refuse(req, 13);
    return done(req);
  }
  Reply logout(const RemoteRequest& req) { return running ? refuse(req, 20) : done(req); }

  Reply start(const RemoteRequest& req) {
    const auto n = number(req.args[0]);
    if (!n || *n < 0 || *n > 63) return refuse(req, 15);
    if (*n != options.program) return refuse(req, 15);  // no such function in the project
    running = true;
    asio::post(io, [this] { open_server(); });
    return {done(req).text, options.start_time};
  }
  Reply stop(const RemoteRequest& req) {
    end_program();
    return done(req);
  }
  // The program ends ($Stop, or the controller stopping what a silent client started): its move, paused
  // or not, is abandoned where the arm stands, and its port closes. With the mutex held.
  void end_program() {
    running = paused = moving = false;
    ++program_run;
    parked = nullptr;
    asio::post(io, [this] { close_server(); });
  }
  Reply pause(const RemoteRequest& req) {
    paused = true;
    running = false;
    return done(req);
  }
  // Continue turns the motors back on, and the program goes on with what it was doing (a paused move
  // goes on to its target).
  Reply resume(const RemoteRequest& req) {
    paused = false;
    running = motors = true;
    if (parked) asio::post(io, std::exchange(parked, nullptr));
    return done(req);
  }
  // The safeguard opening during a move pauses the program and cuts motor power (Auto mode); closing it
  // continues nothing. With the mutex held.
  void set_safeguard(bool open) {
    safeguard = open;
    if (open && moving && running) {
      paused = true;
      running = motors = false;
    }
  }
  // A paused program executes nothing: what it was about to do waits for Continue. With the mutex held.
  bool parked_while_paused(std::function<void()> step) {
    if (paused) parked = std::move(step);
    return paused;
  }
  Reply reset(const RemoteRequest& req) {
    if (estop) return refuse(req, 20);  // the e-stop switch is still pressed
    controller_error = 0;
    return done(req);
  }
  // Robot 0 is every robot; this controller has one.
  static bool robot_number(const std::string& s) {
    const auto n = number(s);
    return n && (*n == 0 || *n == 1);
  }
  Reply motors_on(const RemoteRequest& req) {
    if (!robot_number(req.args[0])) return refuse(req, 15);
    motors = true;
    return {done(req).text, options.motors_on_time};
  }
  Reply motors_off(const RemoteRequest& req) {
    if (!robot_number(req.args[0])) return refuse(req, 15);
    motors = false;
    return done(req);
  }
  Reply set_robot(const RemoteRequest& req) { return number(req.args[0]) == 1 ? done(req) : refuse(req, 15); }
  Reply get_robot(const RemoteRequest& req) { return {fmt::format("#{},1", req.name)}; }
  Reply home(const RemoteRequest& req) {
    if (!robot_number(req.args[0])) return refuse(req, 15);
    if (!motors) return refuse(req, 20);
    return {done(req).text, move_time(arm_pose.reported, options.start), options.start};
  }

  // GetIO / GetIOByte / GetIOWord and their MemIO twins: the name says the space and the width.
  struct IoPort {
    std::vector<bool>* bits;
    int width;
  };
  IoPort io_port(const RemoteRequest& req) {
    const std::string n = lower(req.name);
    return {n.find("mem") != std::string::npos ? &mem_bits : &io_bits, n.ends_with("byte")   ? 8
                                                                       : n.ends_with("word") ? 16
                                                                                             : 1};
  }
  Reply io_get(const RemoteRequest& req) {
    const IoPort p = io_port(req);
    const auto port = number(req.args[0]);
    if (!port || *port < 0 || (*port + 1) * p.width > kIoBits) return refuse(req, 15);
    int v = 0;
    for (int i = 0; i < p.width; ++i) v |= (*p.bits)[*port * p.width + i] ? 1 << i : 0;
    if (p.width == 1) return {fmt::format("#{},{}", req.name, v)};
    return {fmt::format("#{},{:0{}X}", req.name, v, p.width / 4)};
  }
  Reply io_set(const RemoteRequest& req) {
    const IoPort p = io_port(req);
    const auto port = number(req.args[0]);
    const auto v = parse_io_value(req.args[1]);
    if (!port || *port < 0 || (*port + 1) * p.width > kIoBits || !v || *v < 0 || *v >= (1 << p.width))
      return refuse(req, 15);
    for (int i = 0; i < p.width; ++i) (*p.bits)[*port * p.width + i] = (*v >> i) & 1;
    return done(req);
  }

  std::map<std::string, std::string>::iterator variable(const std::string& name) {
    return std::find_if(options.variables.begin(), options.variables.end(),
                        [&](const auto& kv) { return lower(kv.first) == lower(name); });
  }
  Reply get_variable(const RemoteRequest& req) {
    const auto it = variable(req.args[0]);
    if (it == options.variables.end()) return refuse(req, 15);
    return {fmt::format("#{},{}", req.name, it->second)};
  }
  Reply set_variable(const RemoteRequest& req) {
    const auto it = variable(req.args[0]);
    if (it == options.variables.end()) return refuse(req, 15);
    it->second = req.args[1];
    return done(req);
  }

  Reply get_status(const RemoteRequest& req) {
    // Test Teach Auto Warning SError Safeguard EStop Error Paused Running Ready, then the code
    const bool flags[] = {false,  teach,   !teach, false, false, safeguard, estop, controller_error != 0,
                          paused, running, ready()};
    std::string f;
    for (bool b : flags) f += b ? '1' : '0';
    return {fmt::format("#{},{},{:04d}", req.name, f, controller_error)};
  }

  // The command must come in double quotes; this controller runs nothing of it.
  Reply execute(const RemoteRequest& req) {
    const std::string& c = req.args[0];
    if (c.size() < 2 || c.front() != '"' || c.back() != '"') return refuse(req, 12);
    return done(req);
  }
  Reply abort(const RemoteRequest& req) { return done(req); }
  Reply get_alarms(const RemoteRequest& req) { return {fmt::format("#{},0", req.name)}; }
  Reply reset_alarm(const RemoteRequest& req) { return number(req.args[0]) ? done(req) : refuse(req, 15); }

  // --- the pose server (handeye_server.prg) ------------------------------------------------------------

  // WaitNet: listen for one client while the program runs.
  void open_server() {
    {
      std::lock_guard lock(mutex);
      if (!running) return;
    }
    if (server_acceptor.is_open() || server_client) return;
    asio::error_code ec;
    server_acceptor.open(tcp::v4(), ec);
    server_acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
    server_acceptor.set_option(reuse_port(true), ec);  // beside server_port_held
    server_acceptor.bind({asio::ip::make_address("127.0.0.1"), server_port}, ec);
    server_acceptor.listen(1, ec);
    set_listening(true);
    server_acceptor.async_accept([this](const asio::error_code& e, tcp::socket socket) {
      if (e) return;
      asio::error_code ignored;
      server_acceptor.close(ignored);  // one client: others are refused until it goes
      auto s = std::make_shared<tcp::socket>(std::move(socket));
      sockets.insert(s);
      server_client = s;
      {
        std::lock_guard lock(mutex);
        ++server_clients;
        listening = false;
      }
      changed.notify_all();
      server_session(s, std::make_shared<asio::streambuf>());
    });
  }

  void set_listening(bool on) {
    {
      std::lock_guard lock(mutex);
      listening = on;
    }
    changed.notify_all();
  }

  void close_server() {
    asio::error_code ec;
    server_acceptor.close(ec);
    set_listening(false);
    if (server_client) {
      server_client->close(ec);
      sockets.erase(server_client);
      server_client.reset();  // before its read fails: the program is gone, nothing reopens
    }
  }

  void server_session(std::shared_ptr<tcp::socket> s, std::shared_ptr<asio::streambuf> buf) {
    read_line(s, buf, "\r\n", [this, s, buf](const std::string& line) { serve(s, buf, line); });
  }

  void serve(std::shared_ptr<tcp::socket> s, std::shared_ptr<asio::streambuf> buf, const std::string& line) {
    {
      std::lock_guard lock(mutex);
      if (parked_while_paused([this, s, buf, line] { serve(s, buf, line); })) return;
    }
    auto next = [this, s, buf] { server_session(s, buf); };
    const std::vector<std::string> t = split(line, ' ');
    const std::string request = lower(t[0]);  // the program compares UCase$ of the request
    if (request == "pose" && t.size() == 1) return reply(s, {report_pose()}, "\r\n", next);
    if (request != "go") return reply(s, {"ERR 12 unknown request"}, "\r\n", next);
    const std::optional<EpsonPose> target = parse_go(t);
    if (!target) return reply(s, {"ERR 12 GO needs six numbers"}, "\r\n", next);
    go(s, *target, next);
  }

  // As drivers/epson/handeye_server.prg answers POSE: the pose, then the joints of the same instant.
  std::string report_pose() {
    std::lock_guard lock(mutex);
    const EpsonPose& reported = arm_pose.reported;
    const Joints& q = arm_pose.joints;
    return fmt::format(
        "POSE {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f}",
        reported.x_mm, reported.y_mm, reported.z_mm, reported.u_deg, reported.v_deg, reported.w_deg, q[0],
        q[1], q[2], q[3], q[4], q[5]);
  }

  // Exactly one reply: ERR with the reason, or OK on arrival.
  template <typename Next>
  void go(std::shared_ptr<tcp::socket> s, const EpsonPose& target, Next next) {
    const std::string refusal = move_refusal(target);
    if (!refusal.empty()) return reply(s, {refusal}, "\r\n", next);
    move(s, target, next);
  }

  std::string move_refusal(const EpsonPose& target) {
    std::lock_guard lock(mutex);
    if (estop) return "ERR 4001 emergency stop";
    if (safeguard) return "ERR 4004 safeguard open";
    if (!motors) return "ERR 4002 motors are off";
    if (!fail_move.empty()) return "ERR 4003 " + std::exchange(fail_move, {});
    // The controller refuses a point its model cannot reach before the arm moves (a motion error, its
    // code made up here as the others are; the text says why).
    if (auto q = inverse_kinematics(arm.nominal(), target.to_isometry(), arm_pose.joints); !q)
      return "ERR 4005 " + q.error().message;
    return {};
  }

  // The move takes its time, during which the safeguard may pause the program.
  template <typename Next>
  void move(std::shared_ptr<tcp::socket> s, const EpsonPose& target, Next next) {
    milliseconds duration;
    int run;
    std::optional<milliseconds> open_for;
    {
      std::lock_guard lock(mutex);
      duration = move_time(arm_pose.reported, target);
      run = program_run;
      moving = true;
      open_for = std::exchange(safeguard_next_move, std::nullopt);
    }
    if (open_for) safeguard_midway(duration / 2, *open_for);
    after(duration, [this, s, target, next, run] { arrive(s, target, next, run); });
  }

  template <typename Next>
  void arrive(std::shared_ptr<tcp::socket> s, const EpsonPose& target, Next next, int run) {
    {
      std::lock_guard lock(mutex);
      if (run != program_run) return;  // the program ended: the move is void, and nothing answers
      // Paused, the arm stopped short of the target (here: where it started); Continue moves on.
      if (parked_while_paused([this, s, target, next] { move(s, target, next); })) return;
      moving = false;
      ++moves;
    }
    arrived(target);  // before OK: what depends on the pose is in place when the client hears of it
    reply(s, {"OK"}, "\r\n", next);
  }

  void safeguard_midway(milliseconds at, milliseconds open_for) {
    after(at, [this, open_for] {
      {
        std::lock_guard lock(mutex);
        set_safeguard(true);
      }
      if (open_for.count() > 0)
        after(open_for, [this] {
          std::lock_guard lock(mutex);
          set_safeguard(false);
        });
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
  return impl_->arm_pose.reported;
}

Eigen::Isometry3d EpsonSim::flange() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->arm_pose.flange;
}

Joints EpsonSim::joints() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->arm_pose.joints;
}

int EpsonSim::moves() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->moves;
}

int EpsonSim::remote_timeouts() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->remote_timeouts;
}

int EpsonSim::server_clients() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->server_clients;
}

int EpsonSim::remote_refusals() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->remote_refusals;
}

bool EpsonSim::wait_server_clients(int count, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(impl_->mutex);
  return impl_->changed.wait_for(lock, timeout, [&] { return impl_->server_clients >= count; });
}

bool EpsonSim::wait_server_listening(std::chrono::milliseconds timeout) const {
  std::unique_lock lock(impl_->mutex);
  return impl_->changed.wait_for(lock, timeout, [&] { return impl_->listening; });
}

void EpsonSim::set_estop(bool on) {
  std::lock_guard lock(impl_->mutex);
  impl_->estop = on;
}

void EpsonSim::set_safeguard(bool open) {
  std::lock_guard lock(impl_->mutex);
  impl_->set_safeguard(open);
}

void EpsonSim::open_safeguard_during_next_move(std::chrono::milliseconds open_for) {
  std::lock_guard lock(impl_->mutex);
  impl_->safeguard_next_move = open_for;
}

void EpsonSim::set_teach_mode(bool teach) {
  std::lock_guard lock(impl_->mutex);
  impl_->teach = teach;
}

void EpsonSim::set_error(int code) {
  std::lock_guard lock(impl_->mutex);
  impl_->controller_error = code;
}

void EpsonSim::set_reply_delay(std::chrono::milliseconds delay) {
  std::lock_guard lock(impl_->mutex);
  impl_->delay = delay;
}

void EpsonSim::refuse_login(int code) {
  std::lock_guard lock(impl_->mutex);
  impl_->login_refusal = code;
}

// Every socket closes; each session's failing read then does what the controller does when its client
// goes (Remote Ethernet takes a new client, the program waits for one again).
// On return every socket is closed: a client's next request meets the closed connection, however late
// the controller's thread runs.
void EpsonSim::drop_connections() {
  std::promise<void> closed;
  asio::post(impl_->io, [impl = impl_.get(), &closed] {
    asio::error_code ec;
    for (const auto& s : impl->sockets) s->close(ec);
    closed.set_value();
  });
  closed.get_future().wait();
}

void EpsonSim::fail_next_move(std::string message) {
  std::lock_guard lock(impl_->mutex);
  impl_->fail_move = std::move(message);
}

}  // namespace handeye
