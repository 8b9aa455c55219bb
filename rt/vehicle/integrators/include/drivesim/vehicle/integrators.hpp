#pragma once
// Fixed-step explicit integrators for x' = f(x) over fixed-size Eigen state vectors: explicit
// Euler, Heun (RK2, trapezoid), Adams–Bashforth 2/3/4 and classical RK4. Header only,
// allocation-free, noexcept (rt-safe): every vector is an Eigen::Matrix<double, N, 1> on the
// stack or inside IntegratorState.
//
// Inputs are held constant over a step (zero-order hold): the caller binds the step's inputs
// into `f`, so f depends on the state only. The multistep methods then use derivatives that were
// evaluated with the *previous* steps' inputs; after an input change they blend old and new
// inputs for k-1 steps (a short, bounded transient; see docs/vehicle/integrators.md).
//
// Adams–Bashforth k (AB-k) needs the derivatives at the last k grid points at a constant step.
// They live in IntegratorState<N>, which the caller keeps next to the state (for the vehicle it
// is a member of SingleTrackState). Every method, not only AB-k, records f(x_n) of each step, so
// switching methods mid-run needs no restart. The history is restarted (and the restart counted)
//   - on reset(): the caller changed the state discontinuously (fault reset, teleport);
//   - automatically when x differs from the state the last step produced (someone edited it
//     without calling reset(); rebase() tells the integrator an edit is one f does not see, such
//     as wrapping an angle by 2π);
//   - automatically when dt differs from the last step's by more than 1e-9 relative: AB-k's
//     coefficients assume equally spaced points. The core takes one longer step after overruns
//     (at most 10 periods), which therefore restarts the history twice (longer step, then back).
// After a restart AB-k takes RK4 steps until it has k equally spaced derivatives (k-1 steps),
// so it is k-th order from the start. Those start-up steps cost four evaluations of f: the
// worst-case execution time of every AB-k step is therefore RK4's, and the real-time budget must
// be sized for it (an overrun makes the next k-1 steps as expensive as RK4).
//
// Cost in evaluations of f per step (steady state / worst case): Euler 1/1, Heun 2/2,
// AB-k 1/4, RK4 4/4.

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string_view>

namespace drivesim::vehicle {

enum class Integrator : std::uint8_t {
  kEuler = 0,  // explicit Euler, order 1
  kHeun = 1,   // Heun / explicit trapezoid (RK2), order 2
  kAb2 = 2,    // Adams–Bashforth 2, order 2
  kAb3 = 3,    // Adams–Bashforth 3, order 3
  kAb4 = 4,    // Adams–Bashforth 4, order 4
  kRk4 = 5,    // classical Runge–Kutta 4, order 4
};

inline constexpr std::array<Integrator, 6> kAllIntegrators = {
    Integrator::kEuler, Integrator::kHeun, Integrator::kAb2,
    Integrator::kAb3,   Integrator::kAb4,  Integrator::kRk4};

// The configuration name: "euler", "heun", "ab2", "ab3", "ab4", "rk4".
constexpr std::string_view integrator_name(Integrator m) noexcept {
  switch (m) {
    case Integrator::kEuler: return "euler";
    case Integrator::kHeun: return "heun";
    case Integrator::kAb2: return "ab2";
    case Integrator::kAb3: return "ab3";
    case Integrator::kAb4: return "ab4";
    case Integrator::kRk4: return "rk4";
  }
  return "?";
}

// The inverse of integrator_name (exact, lower case); nullopt for anything else.
constexpr std::optional<Integrator> parse_integrator(std::string_view name) noexcept {
  for (Integrator m : kAllIntegrators) {
    if (integrator_name(m) == name) return m;
  }
  return std::nullopt;
}

// Global order of accuracy p: halving dt divides the error by about 2^p.
constexpr int integrator_order(Integrator m) noexcept {
  switch (m) {
    case Integrator::kEuler: return 1;
    case Integrator::kHeun: return 2;
    case Integrator::kAb2: return 2;
    case Integrator::kAb3: return 3;
    case Integrator::kAb4: return 4;
    case Integrator::kRk4: return 4;
  }
  return 0;
}

// Past derivatives AB-k needs (k); 1 for the one-step methods (they use f(x_n) only).
constexpr int history_length(Integrator m) noexcept {
  switch (m) {
    case Integrator::kAb2: return 2;
    case Integrator::kAb3: return 3;
    case Integrator::kAb4: return 4;
    default: return 1;
  }
}

// Evaluations of f in a steady-state step, and in the worst step (AB-k start-up uses RK4).
constexpr int evaluations_per_step(Integrator m) noexcept {
  switch (m) {
    case Integrator::kHeun: return 2;
    case Integrator::kRk4: return 4;
    default: return 1;
  }
}
constexpr int max_evaluations_per_step(Integrator m) noexcept {
  switch (m) {
    case Integrator::kEuler: return 1;
    case Integrator::kHeun: return 2;
    default: return 4;
  }
}

// Relative dt change that restarts the multistep history.
inline constexpr double kIntegratorDtTolerance = 1e-9;

// The multistep history and its counters. Zero-initialised, so two states that went through the
// same steps are byte-identical (no padding for the doubles-only layouts used here).
template <int N>
struct IntegratorState {
  static_assert(N >= 1, "a state vector has at least one element");
  using Vector = Eigen::Matrix<double, N, 1>;
  static constexpr std::uint32_t kCapacity = 4;  // enough for AB4

  // Ring of f(x_{n-j}), j = 0 … count-1: the newest at `head`, older ones before it.
  std::array<Vector, kCapacity> f{Vector::Zero(), Vector::Zero(), Vector::Zero(), Vector::Zero()};
  Vector x_last = Vector::Zero();  // the state the last step produced
  double dt_last_s = 0.0;          // the last step [s]
  std::uint32_t head = 0;          // ring index of the newest derivative
  std::uint32_t count = 0;         // valid derivatives in the ring (0: restart at the next step)
  std::uint64_t steps = 0;           // steps taken
  std::uint64_t startup_steps = 0;   // AB-k steps taken with RK4 while the history filled
  std::uint64_t resets = 0;          // reset() calls
  std::uint64_t dt_restarts = 0;     // history restarted because dt changed
  std::uint64_t state_restarts = 0;  // history restarted because x was changed from outside

  // The caller changed the state discontinuously: forget the derivative history (rt-safe).
  void reset() noexcept {
    count = 0;
    ++resets;
  }
  // The caller changed the state in a way f does not see (an angle wrapped by 2π): keep the
  // history and accept `x` as the state the last step produced (rt-safe).
  void rebase(const Vector& x) noexcept { x_last = x; }

  // f(x_{n-j}) for j < count (j = 0 is the newest).
  const Vector& past(std::uint32_t j) const noexcept {
    return f[(head + kCapacity - j) % kCapacity];
  }
};

// Advances x by dt [s] with `method` and returns the slope k of the step, x_{n+1} = x_n + dt·k
// (RK4: (k1 + 2k2 + 2k3 + k4)/6), so the caller can report rates consistent with the step.
// f: `Vector f(const Vector&)`, the derivative with the step's inputs held. rt-safe if f is.
//
// This overload takes f(x_n) from the caller (f_xn must equal f(x)): a model that has already
// evaluated its kinematics at x_n for the step's inputs (tyre loads, road planes) then passes the
// first stage without computing it twice. Every method evaluates f only at other points.
template <int N, class F>
Eigen::Matrix<double, N, 1> integrate_slope(Integrator method, IntegratorState<N>& hist,
                                            Eigen::Matrix<double, N, 1>& x, double dt,
                                            const Eigen::Matrix<double, N, 1>& f_xn,
                                            F&& f) noexcept {
  using Vector = Eigen::Matrix<double, N, 1>;
  if (hist.count > 0) {
    if (!(std::abs(dt - hist.dt_last_s) <= kIntegratorDtTolerance * std::abs(hist.dt_last_s))) {
      hist.count = 0;
      ++hist.dt_restarts;
    } else if (x != hist.x_last) {
      hist.count = 0;
      ++hist.state_restarts;
    }
  }
  // f(x_n): the first stage of every method and the newest point of the AB history.
  hist.head = (hist.head + 1) % IntegratorState<N>::kCapacity;
  hist.f[hist.head] = f_xn;
  if (hist.count < IntegratorState<N>::kCapacity) ++hist.count;
  const Vector& f0 = hist.f[hist.head];

  // The stages write into one scratch vector each; x_n stays in x until the update.
  auto rk4 = [&]() -> Vector {
    Vector xs = x + (0.5 * dt) * f0;
    const Vector k2 = f(xs);
    xs = x + (0.5 * dt) * k2;
    const Vector k3 = f(xs);
    xs = x + dt * k3;
    const Vector k4 = f(xs);
    return (f0 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
  };

  Vector slope;
  const auto k = static_cast<std::uint32_t>(history_length(method));
  switch (method) {
    case Integrator::kEuler:
      slope = f0;
      break;
    case Integrator::kHeun: {
      const Vector x2 = x + dt * f0;
      const Vector k2 = f(x2);
      slope = 0.5 * (f0 + k2);
      break;
    }
    case Integrator::kAb2:
    case Integrator::kAb3:
    case Integrator::kAb4:
      if (hist.count < k) {
        slope = rk4();  // start-up: k-1 RK4 steps give k equally spaced derivatives
        ++hist.startup_steps;
      } else if (method == Integrator::kAb2) {
        slope = (3.0 * f0 - hist.past(1)) / 2.0;
      } else if (method == Integrator::kAb3) {
        slope = (23.0 * f0 - 16.0 * hist.past(1) + 5.0 * hist.past(2)) / 12.0;
      } else {
        slope = (55.0 * f0 - 59.0 * hist.past(1) + 37.0 * hist.past(2) - 9.0 * hist.past(3)) / 24.0;
      }
      break;
    case Integrator::kRk4:
    default:
      slope = rk4();
      break;
  }
  x += dt * slope;
  hist.x_last = x;
  hist.dt_last_s = dt;
  ++hist.steps;
  return slope;
}

// The same, evaluating f(x_n) itself.
template <int N, class F>
Eigen::Matrix<double, N, 1> integrate_slope(Integrator method, IntegratorState<N>& hist,
                                            Eigen::Matrix<double, N, 1>& x, double dt,
                                            F&& f) noexcept {
  const Eigen::Matrix<double, N, 1> f_xn = f(static_cast<const Eigen::Matrix<double, N, 1>&>(x));
  return integrate_slope<N>(method, hist, x, dt, f_xn, static_cast<F&&>(f));
}

// Advances x by dt [s] with `method` (see integrate_slope). rt-safe if f is.
template <int N, class F>
void integrate(Integrator method, IntegratorState<N>& hist, Eigen::Matrix<double, N, 1>& x,
               double dt, F&& f) noexcept {
  (void)integrate_slope(method, hist, x, dt, static_cast<F&&>(f));
}

}  // namespace drivesim::vehicle
