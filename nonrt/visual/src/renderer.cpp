#include "drivesim/visual/renderer.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#include "x11_window.hpp"

namespace drivesim::visual {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

const char* kVertex = R"(#version 300 es
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec3 a_colour;
layout(location = 3) in float a_material;
uniform mat4 u_model;
uniform mat4 u_viewproj;
out vec3 v_world;
out vec3 v_normal;
out vec3 v_colour;
flat out int v_material;
void main() {
  vec4 w = u_model * vec4(a_pos, 1.0);
  v_world = w.xyz;
  v_normal = mat3(u_model) * a_normal;
  v_colour = a_colour;
  v_material = int(a_material + 0.5);
  gl_Position = u_viewproj * w;
}
)";

// Lighting: ambient + sun (Lambert, two-sided) by day; at night a dim ambient plus two
// dipped-beam headlamp spots: a smooth cone edge, a cut-off at the lamps' horizon (15 % above
// it), 1/d² fall-off capped at 1.5, and a wrapped cosine 0.4 + 0.6·cos so that a road lit at
// grazing incidence reads as it does to a driver (a real road scatters forward). Procedural
// textures for asphalt and grass. Distance fog after Koschmieder: extinction σ = 3/V for a
// visibility V (5 % contrast threshold), the colour mixed towards the fog colour by exp(−σ·d).
const char* kFragment = R"(#version 300 es
precision highp float;
in vec3 v_world;
in vec3 v_normal;
in vec3 v_colour;
flat in int v_material;
uniform vec3 u_eye;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_colour;
uniform vec3 u_ambient;
uniform float u_fog_sigma;
uniform vec3 u_fog_colour;
uniform int u_night;
uniform vec3 u_lamp_pos[2];
uniform vec3 u_lamp_dir;
uniform vec3 u_lamp_up;
uniform float u_lamp_cos_outer;
uniform float u_lamp_cos_inner;
uniform float u_lamp_intensity;
uniform float u_grass_scale;
uniform float u_asphalt_scale;
uniform sampler2D u_grass_tex;    // texture unit 0 (sRGB, mipmapped, repeated)
uniform sampler2D u_asphalt_tex;  // texture unit 1
uniform int u_grass_tex_on;
uniform int u_asphalt_tex_on;
uniform vec3 u_grass_inv_mean;    // 1 / the texture's mean linear colour
uniform vec3 u_asphalt_inv_mean;
out vec4 o_colour;
float hash(vec2 p) { return fract(sin(dot(p, vec2(127.1, 311.7))) * 43758.5453); }
float vnoise(vec2 p) {
  vec2 i = floor(p), f = fract(p);
  vec2 u = f * f * (3.0 - 2.0 * f);
  return mix(mix(hash(i), hash(i + vec2(1, 0)), u.x), mix(hash(i + vec2(0, 1)), hash(i + vec2(1, 1)), u.x), u.y);
}
void main() {
  vec3 n = normalize(v_normal);
  if (!gl_FrontFacing) n = -n;
  vec3 base = v_colour;
  float dist = length(v_world - u_eye);
  // Texture detail fades with distance (cheap anti-aliasing of the procedural patterns).
  float detail = clamp(1.0 - dist / 400.0, 0.0, 1.0);
  // Image textures, tiled in world metres, divided by their mean (the manifest keeps the colour);
  // sampled outside the branches so that the mipmap level's derivatives are well defined.
  // The grass is sampled a second time, 5.3 times larger and turned by 37°, at half strength:
  // that breaks up the tile's repetition in the middle distance.
  vec2 gq = v_world.xy / u_grass_scale;
  vec3 grass_tex = texture(u_grass_tex, gq).rgb * u_grass_inv_mean *
                   mix(vec3(1.0), texture(u_grass_tex, mat2(0.7986, 0.6018, -0.6018, 0.7986) *
                                                           gq / 5.3).rgb * u_grass_inv_mean, 0.5);
  vec3 asphalt_tex = texture(u_asphalt_tex, v_world.xy / u_asphalt_scale).rgb * u_asphalt_inv_mean;
  if (v_material == 1 && u_asphalt_tex_on == 1) {
    base *= asphalt_tex;
  } else if (v_material == 2 && u_grass_tex_on == 1) {
    base *= grass_tex;
  } else if (v_material == 1) {
    base *= 1.0 + detail * 0.18 * (vnoise(v_world.xy * 6.0) - 0.5);
  } else if (v_material == 2) {
    vec2 q = v_world.xy / u_grass_scale;
    float g = 0.55 * vnoise(q) + 0.3 * vnoise(q * 3.1) + 0.15 * vnoise(q * 9.7);
    base *= 1.0 + mix(0.0, 0.5 * (g - 0.5), clamp(1.0 - dist / 1500.0, 0.0, 1.0));
  }
  vec3 light = u_ambient;
  if (u_night == 0) {
    light += u_sun_colour * max(dot(n, u_sun_dir), 0.0);
  } else {
    for (int i = 0; i < 2; ++i) {
      vec3 L = u_lamp_pos[i] - v_world;
      float d = max(length(L), 0.5);
      vec3 l = L / d;
      float spot = smoothstep(u_lamp_cos_outer, u_lamp_cos_inner, dot(-l, u_lamp_dir));
      // Dipped beam: a cut-off at the lamp's horizon, 15 % of the light above it.
      spot *= 1.0 - 0.85 * smoothstep(-0.005, 0.02, dot(-l, u_lamp_up));
      light += vec3(1.0, 0.97, 0.9) * min(u_lamp_intensity / (d * d), 1.5) * spot *
               (0.4 + 0.6 * max(dot(n, l), 0.0));
    }
    if (v_material == 3) light *= 1.6;  // retro-reflective paint
  }
  vec3 c = base * light;
  float f = exp(-u_fog_sigma * dist);
  o_colour = vec4(mix(u_fog_colour, c, f), 1.0);
}
)";

// The sky: a full-screen triangle at the far plane; the colour from the view ray's elevation.
const char* kSkyVertex = R"(#version 300 es
out vec2 v_ndc;
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
  v_ndc = p;
  gl_Position = vec4(p, 1.0, 1.0);
}
)";
const char* kSkyFragment = R"(#version 300 es
precision highp float;
in vec2 v_ndc;
uniform mat4 u_inv_viewproj;
uniform vec3 u_zenith;
uniform vec3 u_horizon;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_colour;
uniform float u_fog_sigma;
uniform vec3 u_fog_colour;
uniform int u_night;
out vec4 o_colour;
void main() {
  vec4 a = u_inv_viewproj * vec4(v_ndc, -1.0, 1.0);
  vec4 b = u_inv_viewproj * vec4(v_ndc, 1.0, 1.0);
  vec3 dir = normalize(b.xyz / b.w - a.xyz / a.w);
  float e = clamp(dir.z, 0.0, 1.0);
  vec3 c = mix(u_horizon, u_zenith, pow(e, 0.6));
  if (u_night == 0) c += u_sun_colour * pow(max(dot(dir, u_sun_dir), 0.0), 800.0);
  // The sky counts as 10 km of air for the fog.
  float f = exp(-u_fog_sigma * 10000.0);
  o_colour = vec4(mix(u_fog_colour, c, f), 1.0);
}
)";

GLuint compile(GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("visual: shader does not compile: ") + log);
  }
  return s;
}

GLuint link(const char* vs, const char* fs) {
  const GLuint p = glCreateProgram();
  const GLuint v = compile(GL_VERTEX_SHADER, vs), f = compile(GL_FRAGMENT_SHADER, fs);
  glAttachShader(p, v);
  glAttachShader(p, f);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(f);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetProgramInfoLog(p, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("visual: program does not link: ") + log);
  }
  return p;
}

struct GpuMesh {
  GLuint vao = 0, vbo = 0, ibo = 0;
  GLsizei count = 0;
  void upload(const Mesh& m) {
    count = static_cast<GLsizei>(m.indices.size());
    if (!count) return;
    glGenVertexArrays(1, &vao);
    glBindVertexArray(vao);
    glGenBuffers(1, &vbo);
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.vertices.size() * sizeof(Vertex)),
                 m.vertices.data(), GL_STATIC_DRAW);
    glGenBuffers(1, &ibo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER,
                 static_cast<GLsizeiptr>(m.indices.size() * sizeof(std::uint32_t)),
                 m.indices.data(), GL_STATIC_DRAW);
    const auto stride = static_cast<GLsizei>(sizeof(Vertex));
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride,
                          reinterpret_cast<const void*>(offsetof(Vertex, pos)));
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, stride,
                          reinterpret_cast<const void*>(offsetof(Vertex, normal)));
    glEnableVertexAttribArray(2);
    glVertexAttribPointer(2, 3, GL_FLOAT, GL_FALSE, stride,
                          reinterpret_cast<const void*>(offsetof(Vertex, colour)));
    glEnableVertexAttribArray(3);
    glVertexAttribPointer(3, 1, GL_FLOAT, GL_FALSE, stride,
                          reinterpret_cast<const void*>(offsetof(Vertex, material)));
    glBindVertexArray(0);
  }
  void draw() const {
    if (!count) return;
    glBindVertexArray(vao);
    glDrawElements(GL_TRIANGLES, count, GL_UNSIGNED_INT, nullptr);
  }
  void release() {
    if (vao) glDeleteVertexArrays(1, &vao);
    if (vbo) glDeleteBuffers(1, &vbo);
    if (ibo) glDeleteBuffers(1, &ibo);
  }
};

}  // namespace

struct Renderer::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  EGLSurface pbuffer = EGL_NO_SURFACE;        // pbuffer or, on screen, the window surface
  std::unique_ptr<detail::X11Window> window;  // on screen only
  std::uint64_t presented = 0;
  bool terminate = false;  // a display of our own (X11): eglTerminate it on destruction
  bool swap_interval_set = false;
  std::string name = "headless FBO";
  GLuint program = 0, sky = 0, fbo = 0, colour_rb = 0, depth_rb = 0;
  GLuint msaa_fbo = 0, msaa_colour = 0, msaa_depth = 0;  // multisampled target, resolved into fbo
  GLsizei samples = 0;
  GpuMesh world, hood;
  Lighting lighting;
  Headlights lamps;
  float grass_scale = 3, asphalt_scale = 3;
  GLuint textures[2] = {0, 0};  // grass, asphalt (a 1×1 white one when the database has none)
  bool texture_on[2] = {false, false};
  Rgb inv_mean[2] = {Rgb{1, 1, 1}, Rgb{1, 1, 1}};
  std::vector<std::uint8_t> rgba;
  int width = 0, height = 0;

  Impl() = default;
  ~Impl();
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  void open_headless();
  void open_x11(const OutputOptions& output);
  void make_current() const {
    if (eglGetCurrentContext() != context) eglMakeCurrent(display, pbuffer, pbuffer, context);
  }
  // Uniform locations, resolved once at configure time (no string look-ups per frame).
  struct Uniforms {
    GLint w_asphalt_inv_mean, w_asphalt_scale, w_asphalt_tex, w_asphalt_tex_on, w_grass_inv_mean,
        w_grass_tex, w_grass_tex_on;
    GLint w_ambient, w_eye, w_fog_colour, w_fog_sigma, w_grass_scale, w_lamp_cos_inner,
        w_lamp_cos_outer, w_lamp_dir, w_lamp_intensity, w_lamp_pos, w_lamp_up, w_model, w_night,
        w_sun_colour, w_sun_dir, w_viewproj, s_fog_colour, s_fog_sigma, s_horizon, s_inv_viewproj,
        s_night, s_sun_colour, s_sun_dir, s_zenith;
  } u{};
};

namespace {

const EGLint kContextAttr[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0,
                               EGL_NONE};

std::string egl_error() {
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%04x", static_cast<unsigned>(eglGetError()));
  return hex;
}

}  // namespace

// Headless: Mesa's surfaceless platform; otherwise the default display and a pbuffer.
void Renderer::Impl::open_headless() {
  Impl& m = *this;
  auto get_platform = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  bool surfaceless = false;
  if (get_platform && client_ext && std::strstr(client_ext, "EGL_MESA_platform_surfaceless")) {
    m.display = get_platform(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    surfaceless = m.display != EGL_NO_DISPLAY && eglInitialize(m.display, nullptr, nullptr);
  }
  if (!surfaceless) {
    m.display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    if (m.display == EGL_NO_DISPLAY || !eglInitialize(m.display, nullptr, nullptr)) {
      throw EglUnavailable(
          "visual: no EGL display (neither Mesa's surfaceless platform nor the "
          "default display could be initialised)");
    }
  }
  if (!eglBindAPI(EGL_OPENGL_ES_API)) throw EglUnavailable("visual: EGL cannot bind OpenGL ES");
  const EGLint cfg_attr[] = {EGL_SURFACE_TYPE,
                             EGL_PBUFFER_BIT,
                             EGL_RENDERABLE_TYPE,
                             EGL_OPENGL_ES3_BIT,
                             EGL_RED_SIZE,
                             8,
                             EGL_GREEN_SIZE,
                             8,
                             EGL_BLUE_SIZE,
                             8,
                             EGL_NONE};
  EGLConfig cfg = nullptr;
  EGLint n = 0;
  eglChooseConfig(m.display, cfg_attr, &cfg, 1, &n);
  m.context =
      eglCreateContext(m.display, n > 0 ? cfg : EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, kContextAttr);
  if (m.context == EGL_NO_CONTEXT) {
    throw EglUnavailable("visual: cannot create an OpenGL ES 3.0 context (EGL error " +
                         egl_error() + ")");
  }
  if (!surfaceless && n > 0) {
    const EGLint pb[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
    m.pbuffer = eglCreatePbufferSurface(m.display, cfg, pb);
  }
  if (!eglMakeCurrent(m.display, m.pbuffer, m.pbuffer, m.context)) {
    throw EglUnavailable("visual: eglMakeCurrent failed");
  }
}

// On screen: EGL_PLATFORM_X11 on the X server of $DISPLAY, a window of the frame's size, a
// window surface on it, swap interval as asked.
void Renderer::Impl::open_x11(const OutputOptions& output) {
  Impl& m = *this;
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!client_ext || (!std::strstr(client_ext, "EGL_KHR_platform_x11") &&
                      !std::strstr(client_ext, "EGL_EXT_platform_x11"))) {
    throw DisplayUnavailable(
        "visual: --display x11: this EGL has no X11 platform "
        "(EGL_KHR_platform_x11)");
  }
  m.window = std::make_unique<detail::X11Window>();  // throws, naming $DISPLAY
  const std::string where = m.window->display_name();
  m.display = eglGetPlatformDisplay(EGL_PLATFORM_X11_KHR, m.window->native_display(), nullptr);
  if (m.display == EGL_NO_DISPLAY || !eglInitialize(m.display, nullptr, nullptr)) {
    throw DisplayUnavailable("visual: --display x11: no EGL display on the X server '" + where +
                             "' ($DISPLAY; EGL error " + egl_error() + ")");
  }
  m.terminate = true;
  if (!eglBindAPI(EGL_OPENGL_ES_API)) throw EglUnavailable("visual: EGL cannot bind OpenGL ES");
  const EGLint cfg_attr[] = {EGL_SURFACE_TYPE,
                             EGL_WINDOW_BIT,
                             EGL_RENDERABLE_TYPE,
                             EGL_OPENGL_ES3_BIT,
                             EGL_RED_SIZE,
                             8,
                             EGL_GREEN_SIZE,
                             8,
                             EGL_BLUE_SIZE,
                             8,
                             EGL_NONE};
  EGLConfig cfg = nullptr;
  EGLint n = 0;
  if (!eglChooseConfig(m.display, cfg_attr, &cfg, 1, &n) || n < 1) {
    throw DisplayUnavailable(
        "visual: --display x11: no EGL window config with 8-bit RGB and "
        "OpenGL ES 3 on '" +
        where + "'");
  }
  EGLint visual_id = 0;
  eglGetConfigAttrib(m.display, cfg, EGL_NATIVE_VISUAL_ID, &visual_id);
  m.window->create(static_cast<unsigned long>(visual_id), m.width, m.height, output.title);
  m.context = eglCreateContext(m.display, cfg, EGL_NO_CONTEXT, kContextAttr);
  if (m.context == EGL_NO_CONTEXT) {
    throw EglUnavailable("visual: cannot create an OpenGL ES 3.0 context on '" + where +
                         "' (EGL error " + egl_error() + ")");
  }
  m.pbuffer = eglCreatePlatformWindowSurface(m.display, cfg, m.window->native_window(), nullptr);
  if (m.pbuffer == EGL_NO_SURFACE) {
    throw EglUnavailable("visual: --display x11: cannot create the window surface (EGL error " +
                         egl_error() + ")");
  }
  if (!eglMakeCurrent(m.display, m.pbuffer, m.pbuffer, m.context)) {
    throw EglUnavailable("visual: eglMakeCurrent on the window failed (EGL error " + egl_error() +
                         ")");
  }
  m.swap_interval_set = eglSwapInterval(m.display, output.swap_interval) == EGL_TRUE;
  m.name = "X11 window " + std::to_string(m.width) + "x" + std::to_string(m.height) + " on " +
           where +
           (m.swap_interval_set ? ", swap interval " + std::to_string(output.swap_interval)
                                : ", swap interval not settable");
}

Renderer::Renderer(const SceneModel& scene, const VisualDatabase& db, const CameraConfig& camera,
                   const Environment& env, const OutputOptions& output)
    : impl_(std::make_unique<Impl>()), camera_(camera), env_(env) {
  camera_.validate();
  Impl& m = *impl_;
  m.width = camera_.image_width_px();
  m.height = camera_.height_px;
  if (output.output == Output::kX11) {
    m.open_x11(output);
  } else {
    m.open_headless();
  }

  m.program = link(kVertex, kFragment);
  m.sky = link(kSkyVertex, kSkyFragment);
  {
    Impl::Uniforms& u = m.u;
    u.w_ambient = glGetUniformLocation(m.program, "u_ambient");
    u.w_eye = glGetUniformLocation(m.program, "u_eye");
    u.w_fog_colour = glGetUniformLocation(m.program, "u_fog_colour");
    u.w_fog_sigma = glGetUniformLocation(m.program, "u_fog_sigma");
    u.w_grass_scale = glGetUniformLocation(m.program, "u_grass_scale");
    u.w_asphalt_scale = glGetUniformLocation(m.program, "u_asphalt_scale");
    u.w_grass_tex = glGetUniformLocation(m.program, "u_grass_tex");
    u.w_asphalt_tex = glGetUniformLocation(m.program, "u_asphalt_tex");
    u.w_grass_tex_on = glGetUniformLocation(m.program, "u_grass_tex_on");
    u.w_asphalt_tex_on = glGetUniformLocation(m.program, "u_asphalt_tex_on");
    u.w_grass_inv_mean = glGetUniformLocation(m.program, "u_grass_inv_mean");
    u.w_asphalt_inv_mean = glGetUniformLocation(m.program, "u_asphalt_inv_mean");
    u.w_lamp_cos_inner = glGetUniformLocation(m.program, "u_lamp_cos_inner");
    u.w_lamp_cos_outer = glGetUniformLocation(m.program, "u_lamp_cos_outer");
    u.w_lamp_dir = glGetUniformLocation(m.program, "u_lamp_dir");
    u.w_lamp_intensity = glGetUniformLocation(m.program, "u_lamp_intensity");
    u.w_lamp_pos = glGetUniformLocation(m.program, "u_lamp_pos");
    u.w_lamp_up = glGetUniformLocation(m.program, "u_lamp_up");
    u.w_model = glGetUniformLocation(m.program, "u_model");
    u.w_night = glGetUniformLocation(m.program, "u_night");
    u.w_sun_colour = glGetUniformLocation(m.program, "u_sun_colour");
    u.w_sun_dir = glGetUniformLocation(m.program, "u_sun_dir");
    u.w_viewproj = glGetUniformLocation(m.program, "u_viewproj");
    u.s_fog_colour = glGetUniformLocation(m.sky, "u_fog_colour");
    u.s_fog_sigma = glGetUniformLocation(m.sky, "u_fog_sigma");
    u.s_horizon = glGetUniformLocation(m.sky, "u_horizon");
    u.s_inv_viewproj = glGetUniformLocation(m.sky, "u_inv_viewproj");
    u.s_night = glGetUniformLocation(m.sky, "u_night");
    u.s_sun_colour = glGetUniformLocation(m.sky, "u_sun_colour");
    u.s_sun_dir = glGetUniformLocation(m.sky, "u_sun_dir");
    u.s_zenith = glGetUniformLocation(m.sky, "u_zenith");
  }
  m.world.upload(scene.world);
  m.hood.upload(scene.hood);
  m.lighting = db.lighting;
  m.lamps = db.headlights;
  m.grass_scale = static_cast<float>(db.ground_texture_m);
  // Image textures: sRGB8_ALPHA8 (filterable and renderable, so glGenerateMipmap works in ES 3.0),
  // repeated, trilinear. Without one, a 1×1 white texture keeps the samplers complete.
  const TextureEntry* entries[2] = {&db.grass_texture, &db.asphalt_texture};
  glGenTextures(2, m.textures);
  for (std::size_t k = 0; k < 2; ++k) {
    const TextureEntry& e = *entries[k];
    glBindTexture(GL_TEXTURE_2D, m.textures[k]);
    std::vector<std::uint8_t> px{255, 255, 255, 255};
    int tw = 1, th = 1;
    if (e.present()) {
      tw = e.image.width;
      th = e.image.height;
      px.assign(static_cast<std::size_t>(tw) * static_cast<std::size_t>(th) * 4, 255);
      for (std::size_t i = 0; i < px.size() / 4; ++i) {
        for (std::size_t c = 0; c < 3; ++c) px[4 * i + c] = e.image.rgb[3 * i + c];
      }
      m.texture_on[k] = true;
      for (std::size_t c = 0; c < 3; ++c) m.inv_mean[k][c] = 1.0f / e.mean[c];
    }
    glTexImage2D(GL_TEXTURE_2D, 0, GL_SRGB8_ALPHA8, tw, th, 0, GL_RGBA, GL_UNSIGNED_BYTE,
                 px.data());
    glGenerateMipmap(GL_TEXTURE_2D);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  }
  if (db.grass_texture.present()) m.grass_scale = static_cast<float>(db.grass_texture.scale_m);
  m.asphalt_scale = static_cast<float>(db.asphalt_texture.scale_m);

  glGenFramebuffers(1, &m.fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  glGenRenderbuffers(1, &m.colour_rb);
  glBindRenderbuffer(GL_RENDERBUFFER, m.colour_rb);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, m.width, m.height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, m.colour_rb);
  glGenRenderbuffers(1, &m.depth_rb);
  glBindRenderbuffer(GL_RENDERBUFFER, m.depth_rb);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, m.width, m.height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, m.depth_rb);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
    throw std::runtime_error("visual: the off-screen framebuffer is incomplete");
  }
  if (camera_.msaa_samples > 1) {
    GLint max_samples = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    m.samples = std::min<GLsizei>(camera_.msaa_samples, max_samples);
  }
  if (m.samples > 1) {
    glGenFramebuffers(1, &m.msaa_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, m.msaa_fbo);
    glGenRenderbuffers(1, &m.msaa_colour);
    glBindRenderbuffer(GL_RENDERBUFFER, m.msaa_colour);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, m.samples, GL_RGBA8, m.width, m.height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, m.msaa_colour);
    glGenRenderbuffers(1, &m.msaa_depth);
    glBindRenderbuffer(GL_RENDERBUFFER, m.msaa_depth);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, m.samples, GL_DEPTH_COMPONENT24, m.width,
                                     m.height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, m.msaa_depth);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
      throw std::runtime_error("visual: the multisampled framebuffer is incomplete");
    }
  }
  m.rgba.resize(static_cast<std::size_t>(m.width) * static_cast<std::size_t>(m.height) * 4);
  image_.width = m.width;
  image_.height = m.height;
  image_.rgb.resize(static_cast<std::size_t>(m.width) * static_cast<std::size_t>(m.height) * 3);
  if (glGetError() != GL_NO_ERROR) throw std::runtime_error("visual: GL error at set-up");
}

Renderer::~Renderer() {
  Impl& m = *impl_;
  if (m.context != EGL_NO_CONTEXT) {
    m.make_current();
    m.world.release();
    m.hood.release();
    if (m.textures[0]) glDeleteTextures(2, m.textures);
    if (m.program) glDeleteProgram(m.program);
    if (m.sky) glDeleteProgram(m.sky);
    if (m.fbo) glDeleteFramebuffers(1, &m.fbo);
    if (m.colour_rb) glDeleteRenderbuffers(1, &m.colour_rb);
    if (m.depth_rb) glDeleteRenderbuffers(1, &m.depth_rb);
    if (m.msaa_fbo) glDeleteFramebuffers(1, &m.msaa_fbo);
    if (m.msaa_colour) glDeleteRenderbuffers(1, &m.msaa_colour);
    if (m.msaa_depth) glDeleteRenderbuffers(1, &m.msaa_depth);
  }
  // The EGL objects go in ~Impl, which also runs when the constructor throws half-way.
}

Renderer::Impl::~Impl() {
  if (context != EGL_NO_CONTEXT) {
    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(display, context);
  }
  if (pbuffer != EGL_NO_SURFACE) eglDestroySurface(display, pbuffer);
  // No eglTerminate of the headless display: it is shared by every renderer of the process.
  // The X11 one is this renderer's own and goes before its X connection.
  if (terminate) {
    eglTerminate(display);
    eglReleaseThread();
  }
  window.reset();
}

bool Renderer::on_screen() const noexcept { return impl_->window != nullptr; }
std::string Renderer::output_name() const { return impl_->name; }
std::uint64_t Renderer::presented() const noexcept { return impl_->presented; }
bool Renderer::window_closed() noexcept { return impl_->window && impl_->window->poll_closed(); }

std::string Renderer::gl_renderer() const {
  impl_->make_current();
  const auto* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* v = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  return std::string(r ? r : "?") + ", " + (v ? v : "?");
}

const Image& Renderer::render(const Pose& vehicle, double /*t_s*/) {
  Impl& m = *impl_;
  m.make_current();
  const Lighting& L = m.lighting;
  const bool night = env_.night;
  const float sigma =
      env_.fog_visibility_m > 0 ? static_cast<float>(3.0 / env_.fog_visibility_m) : 0.0f;
  const Rgb& fog = night ? L.fog_night : L.fog_day;
  const Rgb& amb = night ? L.ambient_night : L.ambient_day;
  const double el = L.sun_elevation_deg * kDeg, az = L.sun_azimuth_deg * kDeg;
  const Eigen::Vector3f sun(static_cast<float>(std::cos(el) * std::cos(az)),
                            static_cast<float>(std::cos(el) * std::sin(az)),
                            static_cast<float>(std::sin(el)));
  const Eigen::Matrix3d rv = vehicle_rotation(vehicle);
  const Eigen::Vector3d cg(vehicle.x_m, vehicle.y_m, vehicle.z_m);
  Eigen::Vector3d right_lamp = m.lamps.left_m;
  right_lamp.y() = -right_lamp.y();
  const Eigen::Vector3f lamp_pos[2] = {(cg + rv * m.lamps.left_m).cast<float>(),
                                       (cg + rv * right_lamp).cast<float>()};
  const double aim = m.lamps.aim_down_deg * kDeg;
  const Eigen::Vector3f lamp_dir =
      (rv * Eigen::Vector3d(std::cos(aim), 0, -std::sin(aim))).cast<float>();
  const Eigen::Vector3f lamp_up = (rv * Eigen::Vector3d::UnitZ()).cast<float>();
  const auto cos_outer = static_cast<float>(std::cos(m.lamps.half_angle_deg * kDeg));
  const auto cos_inner = static_cast<float>(std::cos(0.6 * m.lamps.half_angle_deg * kDeg));

  glBindFramebuffer(GL_FRAMEBUFFER, m.samples > 1 ? m.msaa_fbo : m.fbo);
  glDisable(GL_CULL_FACE);
  glDepthMask(GL_TRUE);
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  const Eigen::Matrix4f proj = projection_matrix(camera_);
  for (int ch = 0; ch < camera_.channels; ++ch) {
    glViewport(ch * camera_.width_px, 0, camera_.width_px, camera_.height_px);
    const Eigen::Matrix4f view = view_matrix(camera_, vehicle, ch);
    const Eigen::Matrix4f vp = proj * view;
    const Eigen::Vector3f eye = eye_position(camera_, vehicle).cast<float>();

    // Sky first, no depth.
    glDisable(GL_DEPTH_TEST);
    glUseProgram(m.sky);
    const Eigen::Matrix4f inv = vp.inverse();
    glUniformMatrix4fv(m.u.s_inv_viewproj, 1, GL_FALSE, inv.data());
    const Rgb& zen = night ? L.sky_zenith_night : L.sky_zenith_day;
    const Rgb& hor = night ? L.sky_horizon_night : L.sky_horizon_day;
    glUniform3fv(m.u.s_zenith, 1, zen.data());
    glUniform3fv(m.u.s_horizon, 1, hor.data());
    glUniform3fv(m.u.s_sun_dir, 1, sun.data());
    glUniform3fv(m.u.s_sun_colour, 1, L.sun_colour.data());
    glUniform1f(m.u.s_fog_sigma, sigma);
    glUniform3fv(m.u.s_fog_colour, 1, fog.data());
    glUniform1i(m.u.s_night, night ? 1 : 0);
    glBindVertexArray(m.world.vao);
    glDrawArrays(GL_TRIANGLES, 0, 3);

    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LEQUAL);
    glUseProgram(m.program);
    glUniformMatrix4fv(m.u.w_viewproj, 1, GL_FALSE, vp.data());
    glUniform3fv(m.u.w_eye, 1, eye.data());
    glUniform3fv(m.u.w_sun_dir, 1, sun.data());
    glUniform3fv(m.u.w_sun_colour, 1, L.sun_colour.data());
    glUniform3fv(m.u.w_ambient, 1, amb.data());
    glUniform1f(m.u.w_fog_sigma, sigma);
    glUniform3fv(m.u.w_fog_colour, 1, fog.data());
    glUniform1i(m.u.w_night, night ? 1 : 0);
    glUniform3fv(m.u.w_lamp_pos, 2, lamp_pos[0].data());
    glUniform3fv(m.u.w_lamp_dir, 1, lamp_dir.data());
    glUniform3fv(m.u.w_lamp_up, 1, lamp_up.data());
    glUniform1f(m.u.w_lamp_cos_outer, cos_outer);
    glUniform1f(m.u.w_lamp_cos_inner, cos_inner);
    glUniform1f(m.u.w_lamp_intensity, static_cast<float>(m.lamps.intensity));
    glUniform1f(m.u.w_grass_scale, m.grass_scale);
    glUniform1f(m.u.w_asphalt_scale, m.asphalt_scale);
    glUniform1i(m.u.w_grass_tex, 0);
    glUniform1i(m.u.w_asphalt_tex, 1);
    glUniform1i(m.u.w_grass_tex_on, m.texture_on[0] ? 1 : 0);
    glUniform1i(m.u.w_asphalt_tex_on, m.texture_on[1] ? 1 : 0);
    glUniform3fv(m.u.w_grass_inv_mean, 1, m.inv_mean[0].data());
    glUniform3fv(m.u.w_asphalt_inv_mean, 1, m.inv_mean[1].data());
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, m.textures[0]);
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_2D, m.textures[1]);
    const Eigen::Matrix4f identity = Eigen::Matrix4f::Identity();
    glUniformMatrix4fv(m.u.w_model, 1, GL_FALSE, identity.data());
    m.world.draw();
    // The hood rides with the car; cleared depth so the road never pokes through it.
    glClear(GL_DEPTH_BUFFER_BIT);
    Eigen::Matrix4d model = Eigen::Matrix4d::Identity();
    model.topLeftCorner<3, 3>() = rv;
    model.topRightCorner<3, 1>() = cg;
    const Eigen::Matrix4f modelf = model.cast<float>();
    glUniformMatrix4fv(m.u.w_model, 1, GL_FALSE, modelf.data());
    m.hood.draw();
  }
  glBindVertexArray(0);
  if (m.samples > 1) {  // resolve the samples into the single-sampled target
    glBindFramebuffer(GL_READ_FRAMEBUFFER, m.msaa_fbo);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, m.fbo);
    glBlitFramebuffer(0, 0, m.width, m.height, 0, 0, m.width, m.height, GL_COLOR_BUFFER_BIT,
                      GL_NEAREST);
    glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  }
  if (m.window) {  // on screen: the FBO to the window's back buffer, read back from there
    glBindFramebuffer(GL_READ_FRAMEBUFFER, m.fbo);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    glBlitFramebuffer(0, 0, m.width, m.height, 0, 0, m.width, m.height, GL_COLOR_BUFFER_BIT,
                      GL_NEAREST);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
  }
  glReadPixels(0, 0, m.width, m.height, GL_RGBA, GL_UNSIGNED_BYTE, m.rgba.data());
  if (m.window) {
    if (eglSwapBuffers(m.display, m.pbuffer)) ++m.presented;
    m.window->poll_closed();  // keep the event queue drained
  }
  // GL's rows start at the bottom; the image's at the top.
  const auto w = static_cast<std::size_t>(m.width);
  for (std::size_t y = 0; y < static_cast<std::size_t>(m.height); ++y) {
    const std::uint8_t* src = &m.rgba[(static_cast<std::size_t>(m.height) - 1 - y) * w * 4];
    std::uint8_t* dst = &image_.rgb[y * w * 3];
    for (std::size_t x = 0; x < w; ++x) {
      dst[3 * x] = src[4 * x];
      dst[3 * x + 1] = src[4 * x + 1];
      dst[3 * x + 2] = src[4 * x + 2];
    }
  }
  return image_;
}

}  // namespace drivesim::visual
