// The on-screen output (--display x11) for real, under Xvfb: each test starts its own
// `Xvfb :N -screen 0 800x600x24` on a free display number (skipped, saying why, when Xvfb is
// not installed or cannot start). The window's contents are checked against the headless frame
// of the same pose, both as read back before the swap and as the X server holds them after it
// (XGetImage on the root window), in-process and through the drivesim-visual program.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "drivesim/visual/image.hpp"
#include "drivesim/visual/renderer.hpp"
#include "drivesim/visual/scene.hpp"
#include "visual_test_support.hpp"
// After everything that includes Eigen: the X headers' macros (Success, None…) break it.
// clang-format off
#include <X11/Xlib.h>
#include <X11/Xutil.h>
// clang-format on

extern char** environ;

namespace {

namespace fs = std::filesystem;
using namespace drivesim::visual;

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

bool display_number_free(int n) {
  return !fs::exists("/tmp/.X" + std::to_string(n) + "-lock") &&
         !fs::exists("/tmp/.X11-unix/X" + std::to_string(n));
}

// An Xvfb server of our own on a free display number, and a connection to it.
class Xvfb {
 public:
  Xvfb() {
    if (std::system("command -v Xvfb >/dev/null 2>&1") != 0) {
      why_ = "Xvfb is not installed (Debian package xvfb)";
      return;
    }
    int n = 90 + static_cast<int>(getpid() % 300);
    for (int attempt = 0; attempt < 8 && !dpy_; ++attempt, n = 90 + (n - 90 + 37) % 300) {
      if (!display_number_free(n)) continue;
      start(n);
    }
    if (!dpy_ && why_.empty()) why_ = "no free display number for Xvfb";
  }
  ~Xvfb() {
    if (dpy_) XCloseDisplay(dpy_);
    stop();
  }
  Xvfb(const Xvfb&) = delete;
  Xvfb& operator=(const Xvfb&) = delete;

  ::Display* display() const { return dpy_; }
  const std::string& name() const { return name_; }
  const std::string& why() const { return why_; }

 private:
  void start(int n) {
    const std::string name = ":" + std::to_string(n);
    const std::string log =
        (fs::temp_directory_path() / ("drivesim_xvfb" + std::to_string(n) + ".log")).string();
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    std::string a0 = "Xvfb", a2 = "-screen", a3 = "0", a4 = "800x600x24", a5 = "-nolisten",
                a6 = "tcp";
    std::string a1 = name;
    char* argv[] = {a0.data(), a1.data(), a2.data(), a3.data(),
                    a4.data(), a5.data(), a6.data(), nullptr};
    const int rc = posix_spawnp(&pid_, "Xvfb", &fa, nullptr, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) {
      why_ = std::string("cannot start Xvfb: ") + std::strerror(rc);
      pid_ = -1;
      return;
    }
    const double t0 = now_s();
    while (now_s() - t0 < 15) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {  // exited: the number was taken, or no Xvfb
        pid_ = -1;
        why_ = "Xvfb " + name + " exited at start (see " + log + ")";
        return;
      }
      if (fs::exists("/tmp/.X11-unix/X" + std::to_string(n))) {
        dpy_ = XOpenDisplay(name.c_str());
        if (dpy_) {
          name_ = name;
          why_.clear();
          return;
        }
      }
      usleep(20000);
    }
    why_ = "Xvfb " + name + " did not accept connections within 15 s (see " + log + ")";
    stop();
  }
  void stop() {
    if (pid_ <= 0) return;
    kill(pid_, SIGTERM);
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
  }
  pid_t pid_ = -1;
  ::Display* dpy_ = nullptr;
  std::string name_, why_;
};

#define XVFB_OR_SKIP(x) \
  Xvfb x;               \
  if (!x.display()) GTEST_SKIP() << "no Xvfb for the on-screen test: " << x.why()

// What the X server holds at (0, 0, w, h) of the root window, as an Image.
Image grab_root(::Display* dpy, int w, int h) {
  Image img;
  XSync(dpy, False);
  XImage* xi = XGetImage(dpy, DefaultRootWindow(dpy), 0, 0, static_cast<unsigned>(w),
                         static_cast<unsigned>(h), AllPlanes, ZPixmap);
  if (!xi) return img;
  img.width = w;
  img.height = h;
  img.rgb.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const unsigned long p = XGetPixel(xi, x, y);
      std::uint8_t* d = &img.rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                                  static_cast<std::size_t>(x)) *
                                 3];
      d[0] = static_cast<std::uint8_t>((p & xi->red_mask) >> __builtin_ctzl(xi->red_mask));
      d[1] = static_cast<std::uint8_t>((p & xi->green_mask) >> __builtin_ctzl(xi->green_mask));
      d[2] = static_cast<std::uint8_t>((p & xi->blue_mask) >> __builtin_ctzl(xi->blue_mask));
    }
  }
  XDestroyImage(xi);
  return img;
}

// The tolerance of the golden tests: mean |difference| under 1/255, under 1 % of the pixels
// more than 24/255 off.
void expect_same_frame(const Image& a, const Image& b, const std::string& what) {
  ASSERT_EQ(a.width, b.width) << what;
  ASSERT_EQ(a.height, b.height) << what;
  const ImageDiff d = compare(a, b, 24);
  EXPECT_LT(d.mean_abs, 1.0) << what;
  EXPECT_LT(d.fraction_over, 0.01) << what;
}

const Pose kPose{230.0, 0.0, 0.58, 0, 0, 0};  // the ISO 3888-1 approach (the golden frame's)

TEST(X11, WindowShowsTheHeadlessFrame) {
  XVFB_OR_SKIP(x);
  setenv("DISPLAY", x.name().c_str(), 1);
  const VisualDatabase db = test::shipped_database();
  const SceneModel scene =
      build_scene(test::shipped_scenario("iso3888-1-double-lane-change.toml"), db, {});
  CameraConfig cam = db.camera;
  cam.width_px = 160;
  cam.height_px = 120;
  const Environment env{0.0, false};
  DRIVESIM_RENDERER_OR_SKIP(headless, scene, db, cam, env);
  const Image expected = headless->render(kPose, 0);
  EXPECT_FALSE(headless->on_screen());
  EXPECT_EQ(headless->presented(), 0u);

  OutputOptions out;
  out.output = Output::kX11;
  out.title = "drivesim-visual x11 test";
  Renderer win(scene, db, cam, env, out);
  EXPECT_TRUE(win.on_screen());
  EXPECT_NE(win.output_name().find("X11 window 160x120 on " + x.name()), std::string::npos)
      << win.output_name();
  // Read back from the window's back buffer just before the swap.
  const Image shown = win.render(kPose, 0);
  EXPECT_EQ(win.presented(), 1u);
  expect_same_frame(shown, expected, "window back buffer vs headless");
  // The frame is not a blank: sky above, road below.
  EXPECT_GT(std::abs(test::mean_luma(expected, 0, 160, 0, 20) -
                     test::mean_luma(expected, 0, 160, 100, 120)),
            20.0);

  // And the X server holds it after the swap: the window is at (0, 0), no window manager.
  Image got;
  ImageDiff d{};
  const double t0 = now_s();
  do {
    got = grab_root(x.display(), 160, 120);
    ASSERT_EQ(got.width, 160) << "XGetImage failed";
    d = compare(got, expected, 24);
    if (d.mean_abs < 1.0 && d.fraction_over < 0.01) break;
    usleep(20000);
  } while (now_s() - t0 < 3);
  EXPECT_LT(d.mean_abs, 1.0) << "the root window after the swap vs headless";
  EXPECT_LT(d.fraction_over, 0.01);
  if (d.mean_abs >= 1.0) write_png(fs::temp_directory_path() / "x11-root-actual.png", got);

  // A second pose is presented too (the window follows the frames).
  const Pose p2{240.0, 0.0, 0.58, 0, 0, 0.3};
  const Image expected2 = headless->render(p2, 0);
  win.render(p2, 0);
  EXPECT_EQ(win.presented(), 2u);
  const double t1 = now_s();
  do {
    got = grab_root(x.display(), 160, 120);
    d = compare(got, expected2, 24);
    if (d.mean_abs < 1.0 && d.fraction_over < 0.01) break;
    usleep(20000);
  } while (now_s() - t1 < 3);
  EXPECT_LT(d.mean_abs, 1.0) << "second frame on the root window";
  EXPECT_GT(compare(got, expected, 24).mean_abs, 2.0) << "the window still shows the first frame";
}

TEST(X11, ClosingTheWindowIsSeen) {
  XVFB_OR_SKIP(x);
  setenv("DISPLAY", x.name().c_str(), 1);
  const VisualDatabase db = test::shipped_database();
  const SceneModel scene = build_scene(test::shipped_scenario("demo.toml"), db, {});
  CameraConfig cam = db.camera;
  cam.width_px = 64;
  cam.height_px = 48;
  OutputOptions out;
  out.output = Output::kX11;
  out.title = "drivesim-visual close test";
  Renderer win(scene, db, cam, Environment{0.0, false}, out);
  win.render(Pose{}, 0);
  EXPECT_FALSE(win.window_closed());
  // Find our window among the root's children and ask it to close, as a window manager does.
  ::Display* d = x.display();
  ::Window root_ret = 0, parent = 0, *children = nullptr;
  unsigned n = 0;
  ASSERT_TRUE(XQueryTree(d, DefaultRootWindow(d), &root_ret, &parent, &children, &n));
  ::Window target = 0;
  for (unsigned i = 0; i < n; ++i) {
    char* title = nullptr;
    if (XFetchName(d, children[i], &title) && title) {
      if (std::string(title) == out.title) target = children[i];
      XFree(title);
    }
  }
  if (children) XFree(children);
  ASSERT_NE(target, 0u) << "the window titled '" << out.title << "' is not on the server";
  XEvent ev{};
  ev.xclient.type = ClientMessage;
  ev.xclient.window = target;
  ev.xclient.message_type = XInternAtom(d, "WM_PROTOCOLS", False);
  ev.xclient.format = 32;
  ev.xclient.data.l[0] = static_cast<long>(XInternAtom(d, "WM_DELETE_WINDOW", False));
  XSendEvent(d, target, False, NoEventMask, &ev);
  XSync(d, False);
  bool closed = false;
  const double t0 = now_s();
  while (!(closed = win.window_closed()) && now_s() - t0 < 3) usleep(10000);
  EXPECT_TRUE(closed);
}

struct ProcResult {
  int status = -1;
  std::string out;
};

ProcResult run(const std::string& cmd) {
  ProcResult r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), p)) r.out += buf.data();
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

const std::string kVisual = std::string(DRIVESIM_BIN_DIR) + "/drivesim-visual";
const std::string kIso =
    std::string(DRIVESIM_SOURCE_DIR) + "/config/scenarios/iso3888-1-double-lane-change.toml";

// drivesim offline's output, shown in the window by the program: every frame is presented, and
// the frames it saves (the window's contents before each swap) are the headless frames.
TEST(X11, ProgramPresentsARecordedRun) {
  XVFB_OR_SKIP(x);
  const fs::path dir = fs::temp_directory_path() / ("drivesim_visual_x11_" + x.name().substr(1));
  fs::remove_all(dir);
  const ProcResult off = run(std::string(DRIVESIM_BIN_DIR) + "/drivesim offline --scenario " +
                             kIso + " --duration 1 --no-motion --out " + (dir / "run").string());
  ASSERT_EQ(off.status, 0) << off.out;
  const std::string args = " --scenario " + kIso + " --telemetry " +
                           (dir / "run/telemetry.csv").string() +
                           " --fps 5 --size 160x120 --no-video --from 0.2";
  const ProcResult on = run("DISPLAY=" + x.name() + " " + kVisual + args + " --display x11 --out " +
                            (dir / "x11").string());
  ASSERT_EQ(on.status, 0) << on.out;
  EXPECT_NE(on.out.find("presented 5 frames in the X11 window 160x120 on " + x.name()),
            std::string::npos)
      << on.out;
  const ProcResult off_screen =
      run(kVisual + args + " --display headless -q --out " + (dir / "headless").string());
  ASSERT_EQ(off_screen.status, 0) << off_screen.out;
  EXPECT_EQ(off_screen.out.find("presented"), std::string::npos) << off_screen.out;
  for (int k = 0; k < 5; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d.png", k);
    expect_same_frame(read_png(dir / "x11" / name), read_png(dir / "headless" / name), name);
  }
  EXPECT_FALSE(fs::exists(dir / "x11/frame_00005.png"));
  fs::remove_all(dir);
}

// No X server: a clear error naming $DISPLAY, exit 1 (a runtime failure), and no Xvfb needed.
TEST(X11, NoXServerIsAClearError) {
  int n = 400 + static_cast<int>(getpid() % 200);
  while (!display_number_free(n)) ++n;
  const fs::path dir = fs::temp_directory_path() / "drivesim_visual_x11_none";
  const std::string args = " --scenario " + kIso + " --telemetry /nonexistent.csv --out " +
                           dir.string() + " --display x11";
  const ProcResult r = run("DISPLAY=:" + std::to_string(n) + " " + kVisual + args);
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("cannot open the X display ':" + std::to_string(n) + "'"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("$DISPLAY"), std::string::npos) << r.out;
  const ProcResult unset = run("env -u DISPLAY " + kVisual + args);
  EXPECT_EQ(unset.status, 1) << unset.out;
  EXPECT_NE(unset.out.find("$DISPLAY is not set"), std::string::npos) << unset.out;
  EXPECT_EQ(run(kVisual + " --scenario " + kIso +
                " --telemetry x.csv --out /tmp/x --display "
                "wayland")
                .status,
            2);
}

}  // namespace
