#include "x11_window.hpp"

// Before the X headers: their macros (Success, None…) break Eigen, which renderer.hpp pulls in.
#include "drivesim/visual/renderer.hpp"
// clang-format off
#include <X11/Xlib.h>
#include <X11/Xutil.h>
// clang-format on
#include <time.h>

#include <cstdlib>
#include <stdexcept>
#include <string>

namespace drivesim::visual::detail {

struct X11Window::Impl {
  ::Display* dpy = nullptr;
  ::Window win = 0;
  Colormap cmap = 0;
  Atom wm_delete = 0;
  bool closed = false;
};

X11Window::X11Window() : impl_(std::make_unique<Impl>()) {
  const char* env = std::getenv("DISPLAY");
  impl_->dpy = XOpenDisplay(nullptr);
  if (!impl_->dpy) {
    if (!env || !*env) {
      throw DisplayUnavailable(
          "visual: --display x11: $DISPLAY is not set, so there is no X server to open a "
          "window on (set DISPLAY, e.g. DISPLAY=:0, or leave --display out for headless)");
    }
    throw DisplayUnavailable(std::string("visual: --display x11: cannot open the X display '") +
                             env +
                             "' named by $DISPLAY (no X server reachable there, or access "
                             "refused)");
  }
}

X11Window::~X11Window() {
  if (!impl_->dpy) return;
  if (impl_->win) XDestroyWindow(impl_->dpy, impl_->win);
  if (impl_->cmap) XFreeColormap(impl_->dpy, impl_->cmap);
  XCloseDisplay(impl_->dpy);
}

void* X11Window::native_display() const noexcept { return impl_->dpy; }

std::string X11Window::display_name() const {
  const char* s = DisplayString(impl_->dpy);
  return s ? s : "?";
}

void X11Window::create(unsigned long visual_id, int w, int h, const std::string& title) {
  Impl& m = *impl_;
  XVisualInfo tmpl{};
  tmpl.visualid = visual_id;
  int n = 0;
  XVisualInfo* vi = XGetVisualInfo(m.dpy, VisualIDMask, &tmpl, &n);
  if (!vi || n < 1) {
    if (vi) XFree(vi);
    throw std::runtime_error("visual: --display x11: the EGL config's X visual 0x" +
                             std::to_string(visual_id) + " is not on the X server");
  }
  const ::Window root = RootWindow(m.dpy, vi->screen);
  m.cmap = XCreateColormap(m.dpy, root, vi->visual, AllocNone);
  XSetWindowAttributes attr{};
  attr.colormap = m.cmap;
  attr.background_pixel = 0;
  attr.border_pixel = 0;
  attr.event_mask = StructureNotifyMask | ExposureMask;
  m.win = XCreateWindow(m.dpy, root, 0, 0, static_cast<unsigned>(w), static_cast<unsigned>(h), 0,
                        vi->depth, InputOutput, vi->visual,
                        CWColormap | CWBackPixel | CWBorderPixel | CWEventMask, &attr);
  XFree(vi);
  XStoreName(m.dpy, m.win, title.c_str());
  // A fixed-size window: the frame is the configured size, pixel for pixel.
  XSizeHints hints{};
  hints.flags = PMinSize | PMaxSize | PPosition;
  hints.min_width = hints.max_width = w;
  hints.min_height = hints.max_height = h;
  XSetWMNormalHints(m.dpy, m.win, &hints);
  m.wm_delete = XInternAtom(m.dpy, "WM_DELETE_WINDOW", False);
  XSetWMProtocols(m.dpy, m.win, &m.wm_delete, 1);
  XMapRaised(m.dpy, m.win);
  // Wait (up to 5 s) until the server has mapped it, so the first frame is seen.
  timespec t0{}, now{};
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (;;) {
    XEvent ev;
    if (XCheckTypedWindowEvent(m.dpy, m.win, MapNotify, &ev)) break;
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (now.tv_sec - t0.tv_sec > 5) break;  // a window manager may hold it back; go on
    const timespec ms{0, 1000000};
    nanosleep(&ms, nullptr);
  }
}

void* X11Window::native_window() noexcept { return &impl_->win; }

bool X11Window::poll_closed() noexcept {
  Impl& m = *impl_;
  while (XPending(m.dpy) > 0) {
    XEvent ev;
    XNextEvent(m.dpy, &ev);
    if (ev.type == ClientMessage && static_cast<Atom>(ev.xclient.data.l[0]) == m.wm_delete) {
      m.closed = true;
    } else if (ev.type == DestroyNotify && ev.xdestroywindow.window == m.win) {
      m.closed = true;
      m.win = 0;  // gone already: not destroyed again
    }
  }
  return m.closed;
}

}  // namespace drivesim::visual::detail
