#pragma once
// Pacejka Magic Formula tyre (MF 5.2 / "Pacejka 2002" subset): steady-state forces and moment.
// Pure functions of a constant parameter set: no allocation, no I/O, no clock (rt-safe), except
// load_tire()/read_tire(), which run at configure time only (not rt-safe, may throw).
//
// Axes and signs (ISO 8855 / ISO-W tyre axes, SI units throughout):
//   x forward along the wheel heading (in the road plane), y left, z up; the contact point C is
//   the origin. Forces and moments are those the road exerts on the tyre at C.
//   Longitudinal slip  kappa = -(Vx - omega·Re) / |Vx|   (steady state)
//                            = (omega·Re - Vx) / |Vx|:   > 0 driving, < 0 braking, -1 locked.
//   Slip angle         alpha = atan(-Vy / |Vx|)          (steady state)
//     i.e. alpha > 0 when the contact point moves to the RIGHT of the wheel heading, which is what
//     a front wheel steered LEFT sees at positive speed; alpha > 0 gives Fy > 0 (to the left).
//     With |Vx| in the denominator the lateral force always opposes the lateral sliding, also in
//     reverse. (MF-Tyre .tir files use the opposite sign for alpha, hence a negative PKY1 there;
//     here PKY1 > 0.)
//   Fx > 0 forward (traction), Fy > 0 left, Mz about +z (counter-clockwise seen from above):
//     the aligning moment Mz = -t·Fy is negative for alpha > 0, turning the wheel back towards
//     its direction of travel. My (rolling resistance) opposes the spin.
//
// Model (Pacejka, Tyre and Vehicle Dynamics, 3rd ed. 2012, §4.3.2; MF 5.2 coefficient names):
//   dfz = (Fz - Fz0)/Fz0, lambda_mu = road friction factor mu (1 = the surface the coefficients
//   were measured on).
//   Pure slip  F = D·sin(C·atan(B·x - E·(B·x - atan(B·x)))),   x = kappa or tan(alpha),
//     Dx = (PDX1 + PDX2·dfz)·mu·Fz,   Kx = Fz·(PKX1 + PKX2·dfz)·exp(PKX3·dfz),  Bx = Kx/(Cx·Dx),
//     Ex = PEX1 + PEX2·dfz + PEX3·dfz² (<= 1), Cx = PCX1;
//     Dy = (PDY1 + PDY2·dfz)·mu·Fz,   Ky = PKY1·Fz0·sin(2·atan(Fz/(PKY2·Fz0))), By = Ky/(Cy·Dy),
//     Ey = PEY1 + PEY2·dfz (<= 1), Cy = PCY1.
//   Combined slip: Fx = Gxa·Fx0, Fy = Gyk·Fy0 with the MF cosine weighting functions
//     Gxa = cos(RCX1·atan(Bxa·tan(a) - Exa·(Bxa·tan(a) - atan(Bxa·tan(a))))),
//     Bxa = RBX1·cos(atan(RBX2·kappa)), Exa = REX1 + REX2·dfz;
//     Gyk = cos(RCY1·atan(Byk·kappa - Eyk·(Byk·kappa - atan(Byk·kappa)))),
//     Byk = RBY1·cos(atan(RBY2·tan(a))), Eyk = REY1 + REY2·dfz;
//     weightings are clipped at 0 (with RCX1 > 1 the raw cosine turns negative at extreme slip),
//     and the resultant is finally kept inside the friction ellipse (Fx/Dx)² + (Fy/Dy)² <= 1.
//   Aligning moment: Mz = -t·Fy, pneumatic trail
//     t = Dt·cos(Ct·atan(Bt·at - Et·(Bt·at - atan(Bt·at))))·cos(alpha), at = tan(alpha_eq),
//     tan(alpha_eq) = sqrt(tan²(alpha) + (Kx/Ky)²·kappa²)·sgn(alpha) (MF combined trail),
//     Bt = QBZ1 + QBZ2·dfz + QBZ3·dfz², Ct = QCZ1, Dt = Fz·(R0/Fz0)·(QDZ1 + QDZ2·dfz),
//     Et = QEZ1 + QEZ2·dfz + QEZ3·dfz² (<= 1).
//   Rolling resistance moment |My| = Fz·R0·(QSY1 + QSY3·|Vx|/Vref + QSY4·(Vx/Vref)⁴).
//   Radii: loaded Rl = R0 - Fz/Cz; effective rolling
//     Re = R0 - (Fz0/Cz)·(DREFF·atan(BREFF·Fz/Fz0) + FREFF·Fz/Fz0)   (MF 5.2).
// Not modelled (on purpose, stated): camber (gamma = 0: no camber thrust, no camber terms in
// D, K, E, trail), turn slip and parking torque, the horizontal/vertical shifts SH/SV (ply-steer,
// conicity; they would break the odd symmetry), the residual aligning moment Mzr, the s·Fx
// contribution to Mz, the kappa-induced side force SVyk, the overturning moment Mx, inflation
// pressure and speed effects on friction. Loads above max_load_n are evaluated at max_load_n.

#include <filesystem>
#include <string>

namespace drivesim::config {
class Document;
}

namespace drivesim::vehicle {

struct MagicFormulaParams {
  struct Dimensions {
    double unloaded_radius_m = 0.316;              // R0, free radius [m]
    double nominal_load_n = 4000.0;                // Fz0 (FNOMIN) [N]
    double max_load_n = 10000.0;                   // evaluation limit for Fz [N]
    double vertical_stiffness_n_per_m = 210000.0;  // Cz [N/m]
    double breff = 8.4;   // effective rolling radius, low-load stiffness [-]
    double dreff = 0.27;  // effective rolling radius, peak value [-]
    double freff = 0.07;  // effective rolling radius, high-load stiffness [-]
  } dim;
  struct Longitudinal {
    double pcx1 = 1.6411;    // shape factor Cx [-], 1–3 (the sine's accuracy is tested up to 3)
    double pdx1 = 1.1739;    // friction mu_x at Fz0 [-]
    double pdx2 = -0.16395;  // variation of mu_x with load [-]
    double pex1 = 0.46403;   // curvature Ex at Fz0 [-]
    double pex2 = 0.25022;   // variation of Ex with load [-]
    double pex3 = 0.067842;  // variation of Ex with load squared [-]
    double pkx1 = 22.303;    // slip stiffness Kx/Fz at Fz0 [-] (N per unit slip per N)
    double pkx2 = 0.48896;   // variation of Kx/Fz with load [-]
    double pkx3 = 0.21253;   // exponent of Kx/Fz with load [-]
  } lon;
  struct Lateral {
    double pcy1 = 1.3507;      // shape factor Cy [-], 1–3 (as pcx1)
    double pdy1 = 1.0489;      // friction mu_y at Fz0 [-]
    double pdy2 = -0.18033;    // variation of mu_y with load [-]
    double pey1 = -0.0074722;  // curvature Ey at Fz0 [-]
    double pey2 = -0.0063208;  // variation of Ey with load [-]
    double pky1 = 21.92;       // max cornering stiffness Ky/Fz0 [1/rad] (> 0 in this convention)
    double pky2 = 2.0012;      // Fz/Fz0 at which Ky peaks [-]
  } lat;
  struct Combined {
    double rbx1 = 13.276;    // slope of the Fx weighting vs alpha [-]
    double rbx2 = -13.778;   // variation of that slope with kappa [-]
    double rcx1 = 1.2568;    // shape of the Fx weighting [-]
    double rex1 = 0.65225;   // curvature of the Fx weighting [-]
    double rex2 = -0.24948;  // its variation with load [-]
    double rby1 = 7.1433;    // slope of the Fy weighting vs kappa [-]
    double rby2 = 9.1916;    // variation of that slope with alpha [-]
    double rcy1 = 1.0719;    // shape of the Fy weighting [-]
    double rey1 = -0.27572;  // curvature of the Fy weighting [-]
    double rey2 = 0.32802;   // its variation with load [-]
  } comb;
  struct Aligning {
    double qbz1 = 10.904;      // trail slope Bt at Fz0 [-]
    double qbz2 = -1.8412;     // variation of Bt with load [-]
    double qbz3 = -0.52041;    // variation of Bt with load squared [-]
    double qcz1 = 1.2136;      // trail shape Ct [-]
    double qdz1 = 0.093509;    // peak trail Dt/R0 at Fz0 [-]
    double qdz2 = -0.0092183;  // variation of peak trail with load [-]
    double qez1 = -1.5697;     // trail curvature Et at Fz0 [-]
    double qez2 = 0.33394;     // variation of Et with load [-]
    double qez3 = 0.0;         // variation of Et with load squared [-]
  } align;
  struct RollingResistance {
    double qsy1 = 0.010;  // rolling resistance coefficient [-] (My = Fz·R0·qsy1 at low speed)
    double qsy3 = 0.0;    // linear speed dependency [-]
    double qsy4 = 0.0;    // speed^4 dependency [-]
    double reference_speed_mps = 16.7;  // Vref (LONGVL) [m/s]
  } roll;
  // The low-speed / transient model of the wheel corner (see wheel.hpp).
  struct Transient {
    double longitudinal_stiffness_n_per_m = 358066.0;  // carcass Cx: sigma_x = Kx/Cx [N/m]
    double lateral_stiffness_n_per_m = 102673.0;       // carcass Cy: sigma_y = Ky/Cy [N/m]
    double min_relaxation_length_m = 0.02;             // floor for sigma at very low load [m]
    double low_speed_damping_x_n_s_per_m = 24000.0;    // c_x on the slip velocity at rest [N·s/m]
    double low_speed_damping_y_n_s_per_m = 13000.0;    // c_y on the slip velocity at rest [N·s/m]
    double damping_fade_speed_mps = 4.0;  // damping fades (cosine) to 0 at this speed [m/s]
    // Sliding limit of the deflection: below the low speed u, v may reach this fraction of the
    // peak-slip deflection (sigma·kappa_peak, sigma·tan(alpha_peak)); the limit widens to
    // kappa = tan(alpha) = 1 above the high speed.
    double sliding_limit_peak_fraction = 0.5;   // [-]
    double sliding_limit_low_speed_mps = 0.5;   // [m/s]
    double sliding_limit_high_speed_mps = 5.0;  // [m/s]
  } tr;
};

struct TireForces {
  double fx_n = 0;   // longitudinal force at the contact, wheel frame [N]
  double fy_n = 0;   // lateral force at the contact, wheel frame [N]
  double mz_nm = 0;  // aligning moment about z at the contact [N·m]
};

// The load- and friction-dependent MF factors, evaluated once per load (rt-safe). Fz is
// clamped to [0, max_load_n] and mu to >= 0; D = 0 (no load or no friction) gives zero force.
struct MfCoefficients {
  double fz_n = 0;                                    // load the factors were evaluated at [N]
  double dfz = 0;                                     // (Fz - Fz0)/Fz0 [-]
  double cx = 0, dx_n = 0, ex = 0, kx_n = 0, bx = 0;  // pure longitudinal (D in N, K in N)
  double cy = 0, dy_n = 0, ey = 0, ky_n_per_rad = 0, by = 0;  // pure lateral (K in N/rad)
  double exa = 0, eyk = 0;                                    // combined curvatures [-]
  double bt = 0, ct = 0, dt_m = 0, et = 0;                    // pneumatic trail (Dt in m)
};
MfCoefficients mf_coefficients(const MagicFormulaParams& p, double fz_n, double mu) noexcept;

// Combined-slip forces from precomputed coefficients, with kappa [-] and tan(alpha) [-] as the
// slips. If slope_fx_n is not null it receives dFx/dkappa [N] at this point (pure-slip slope
// times the combined weighting and the ellipse scaling; used by the wheel's implicit step).
TireForces magic_formula(const MagicFormulaParams& p, const MfCoefficients& c, double kappa,
                         double tan_alpha, double* slope_fx_n = nullptr) noexcept;

// Steady-state combined-slip forces for normal load fz_n [N], slip ratio kappa [-], slip angle
// alpha_rad [rad] (|alpha| < pi/2) and road friction factor mu [-]. Fz <= 0 or mu <= 0 → zero.
TireForces magic_formula(const MagicFormulaParams& p, double fz_n, double kappa, double alpha_rad,
                         double mu) noexcept;

double slip_stiffness_n(const MagicFormulaParams& p, double fz_n) noexcept;  // Kx [N/unit slip]
double cornering_stiffness_n_per_rad(const MagicFormulaParams& p, double fz_n) noexcept;  // Ky
double peak_longitudinal_force_n(const MagicFormulaParams& p, double fz_n, double mu) noexcept;
double peak_lateral_force_n(const MagicFormulaParams& p, double fz_n, double mu) noexcept;
// Pure-slip kappa and tan(alpha) at which |F| peaks (solves C·atan(phi) = pi/2 for
// phi = B·x - E·(B·x - atan(B·x)); +inf when C <= 1, where the curve has no peak).
double peak_slip_ratio(const MagicFormulaParams& p, double fz_n, double mu) noexcept;
double peak_tan_slip_angle(const MagicFormulaParams& p, double fz_n, double mu) noexcept;
double peak_slip_ratio(const MfCoefficients& c) noexcept;
double peak_tan_slip_angle(const MfCoefficients& c) noexcept;
double loaded_radius_m(const MagicFormulaParams& p, double fz_n) noexcept;
double effective_rolling_radius_m(const MagicFormulaParams& p, double fz_n) noexcept;
// Magnitude of the rolling resistance moment [N·m] at load fz_n and forward speed vx_mps.
double rolling_resistance_moment_nm(const MagicFormulaParams& p, double fz_n,
                                    double vx_mps) noexcept;

// Reads a tyre file (config/tires/*.toml): every key typed, ranged and with its unit; unknown
// keys are refused; errors name FILE:LINE:COL and the key (config::ConfigError). Not rt-safe.
MagicFormulaParams load_tire(const std::filesystem::path& file, std::string* name = nullptr);
MagicFormulaParams read_tire(const config::Document& doc, std::string* name = nullptr);

}  // namespace drivesim::vehicle
