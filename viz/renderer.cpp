#include "viz/renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include <epoxy/egl.h>
#include <epoxy/gl.h>

#include "common/error.h"

namespace idm::viz {
namespace {

// ---- EGL helpers --------------------------------------------------------------------------------

const char* EglErrorName(EGLint error) {
  switch (error) {
    case EGL_SUCCESS:
      return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CURRENT_SURFACE:
      return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_SURFACE:
      return "EGL_BAD_SURFACE";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    case EGL_BAD_NATIVE_PIXMAP:
      return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW:
      return "EGL_BAD_NATIVE_WINDOW";
    case EGL_CONTEXT_LOST:
      return "EGL_CONTEXT_LOST";
    default:
      return "unknown EGL error";
  }
}

std::string LastEglError() { return EglErrorName(eglGetError()); }

/// True when `ext` is one of the space-separated names in `list` (null-safe).
bool HasExtension(const char* list, const char* ext) {
  if (list == nullptr) return false;
  const size_t n = std::strlen(ext);
  const char* p = list;
  while ((p = std::strstr(p, ext)) != nullptr) {
    const bool starts = p == list || p[-1] == ' ';
    const bool ends = p[n] == '\0' || p[n] == ' ';
    if (starts && ends) return true;
    p += n;
  }
  return false;
}

/// EGL displays are process-wide and one eglTerminate() ends every user. A display that has given
/// a working context stays initialised until the process exits; only a display that failed (or was
/// never used) is terminated. eglTerminate() unloads the driver (Mesa's swrast_dri.so), so every
/// later renderer would pay the driver's load and LLVM start again, and allocations the driver
/// keeps in its own globals become unreachable when it is unloaded: LeakSanitizer reports them as
/// leaks from an "<unknown module>" (112 bytes on Mesa 22.3, seen in every renderer test) that no
/// suppression can name. Contexts and GL objects are still destroyed with their renderer.
struct DisplayState {
  int users = 0;
  bool keep = false;  ///< gave a working context: never terminated
};
struct DisplayRegistry {
  std::mutex mutex;
  std::map<EGLDisplay, DisplayState> displays;
};

DisplayRegistry& Registry() {
  static DisplayRegistry* registry = new DisplayRegistry;  // never destroyed: used by destructors
  return *registry;
}

bool AcquireDisplay(EGLDisplay display, std::string* error) {
  DisplayRegistry& reg = Registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  auto it = reg.displays.find(display);
  if (it == reg.displays.end()) {
    EGLint major = 0, minor = 0;
    if (!eglInitialize(display, &major, &minor)) {
      *error = "eglInitialize failed (" + LastEglError() + ")";
      return false;
    }
    it = reg.displays.emplace(display, DisplayState{}).first;
  }
  ++it->second.users;
  return true;
}

/// Marks `display` as working: it stays initialised after its last renderer.
void KeepDisplay(EGLDisplay display) {
  DisplayRegistry& reg = Registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  auto it = reg.displays.find(display);
  if (it != reg.displays.end()) it->second.keep = true;
}

void ReleaseDisplay(EGLDisplay display) {
  DisplayRegistry& reg = Registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  auto it = reg.displays.find(display);
  if (it == reg.displays.end() || it->second.users == 0) return;
  if (--it->second.users == 0 && !it->second.keep) {
    reg.displays.erase(it);
    eglTerminate(display);
  }
}

struct EglSetup {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  std::string label;  ///< which display it is, for DeviceDescription()
};

/// Initialises `display` and creates a current OpenGL 3.3+ core context on it without a surface.
/// On failure appends "<label>: <reason>" to `log` and leaves nothing initialised.
bool TryCreateContext(EGLDisplay display, const std::string& label, EglSetup* out,
                      std::vector<std::string>* log) {
  auto fail = [&](const std::string& why) {
    log->push_back(label + ": " + why);
    return false;
  };
  if (display == EGL_NO_DISPLAY) return fail("no display (" + LastEglError() + ")");
  std::string error;
  if (!AcquireDisplay(display, &error)) return fail(error);
  auto fail_release = [&](const std::string& why) {
    ReleaseDisplay(display);
    return fail(why);
  };

  const char* extensions = eglQueryString(display, EGL_EXTENSIONS);
  if (!HasExtension(extensions, "EGL_KHR_surfaceless_context")) {
    return fail_release("EGL_KHR_surfaceless_context not supported");
  }
  if (!HasExtension(eglQueryString(display, EGL_CLIENT_APIS), "OpenGL")) {
    return fail_release("the display offers no desktop OpenGL API (EGL_CLIENT_APIS)");
  }
  if (!eglBindAPI(EGL_OPENGL_API)) {
    return fail_release("eglBindAPI(EGL_OPENGL_API) failed (" + LastEglError() + ")");
  }

  // The config does not matter (we render into an FBO), but eglChooseConfig defaults to window
  // surfaces, which headless platforms lack: ask for pbuffer configs, then for any config.
  EGLConfig config = nullptr;
  EGLint num_configs = 0;
  for (EGLint surface_type : {EGLint{EGL_PBUFFER_BIT}, EGLint{0}}) {
    const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE,
                                     surface_type, EGL_NONE};
    if (eglChooseConfig(display, config_attribs, &config, 1, &num_configs) && num_configs > 0) {
      break;
    }
  }
  if (num_configs <= 0) {
    if (!HasExtension(extensions, "EGL_KHR_no_config_context")) {
      return fail_release("no EGLConfig with EGL_OPENGL_BIT");
    }
    config = EGL_NO_CONFIG_KHR;
  }

  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                    3,
                                    EGL_CONTEXT_MINOR_VERSION,
                                    3,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                    EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                    EGL_NONE};
  EGLContext context = eglCreateContext(display, config, EGL_NO_CONTEXT, context_attribs);
  if (context == EGL_NO_CONTEXT) {
    return fail_release("eglCreateContext(OpenGL 3.3 core) failed (" + LastEglError() + ")");
  }
  if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) {
    const std::string why = "eglMakeCurrent(EGL_NO_SURFACE) failed (" + LastEglError() + ")";
    eglDestroyContext(display, context);
    return fail_release(why);
  }
  const int version = epoxy_gl_version();
  if (!epoxy_is_desktop_gl() || version < 33) {
    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(display, context);
    return fail_release("context is OpenGL " + std::to_string(version / 10) + "." +
                        std::to_string(version % 10) + ", need desktop OpenGL >= 3.3 core");
  }
  KeepDisplay(display);
  out->display = display;
  out->context = context;
  out->label = label;
  return true;
}

bool TryDevicePlatform(const char* client_extensions, EglSetup* out,
                       std::vector<std::string>* log) {
  const bool enumeration = HasExtension(client_extensions, "EGL_EXT_device_base") ||
                           HasExtension(client_extensions, "EGL_EXT_device_enumeration");
  const bool query = HasExtension(client_extensions, "EGL_EXT_device_base") ||
                     HasExtension(client_extensions, "EGL_EXT_device_query");
  if (!enumeration || !HasExtension(client_extensions, "EGL_EXT_platform_device")) {
    log->push_back(
        "EGL device platform: not supported (client extensions lack EGL_EXT_device_enumeration "
        "or EGL_EXT_platform_device)");
    return false;
  }
  EGLint num_devices = 0;
  if (!eglQueryDevicesEXT(0, nullptr, &num_devices) || num_devices <= 0) {
    log->push_back("EGL device platform: eglQueryDevicesEXT found no device (" + LastEglError() +
                   ")");
    return false;
  }
  std::vector<EGLDeviceEXT> devices(num_devices);
  eglQueryDevicesEXT(num_devices, devices.data(), &num_devices);
  devices.resize(std::max<EGLint>(num_devices, 0));

  struct Candidate {
    EGLDeviceEXT device;
    std::string label;
    bool software;
  };
  std::vector<Candidate> candidates;
  for (size_t i = 0; i < devices.size(); ++i) {
    const char* device_extensions =
        query ? eglQueryDeviceStringEXT(devices[i], EGL_EXTENSIONS) : nullptr;
    const bool software = HasExtension(device_extensions, "EGL_MESA_device_software");
    std::string label = "EGL device " + std::to_string(i) + "/" + std::to_string(devices.size());
    if (HasExtension(device_extensions, "EGL_EXT_device_drm")) {
      const char* file = eglQueryDeviceStringEXT(devices[i], EGL_DRM_DEVICE_FILE_EXT);
      if (file != nullptr) label += std::string(" ") + file;
    }
    label += software ? " (software)" : " (hardware)";
    candidates.push_back({devices[i], label, software});
  }
  // Hardware devices (GPUs) first, software rasterisers last.
  std::stable_partition(candidates.begin(), candidates.end(),
                        [](const Candidate& c) { return !c.software; });
  for (const Candidate& c : candidates) {
    EGLDisplay display = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, c.device, nullptr);
    if (TryCreateContext(display, c.label, out, log)) return true;
  }
  return false;
}

bool TrySurfacelessPlatform(const char* client_extensions, EglSetup* out,
                            std::vector<std::string>* log) {
  if (!HasExtension(client_extensions, "EGL_EXT_platform_base") ||
      !HasExtension(client_extensions, "EGL_MESA_platform_surfaceless")) {
    log->push_back(
        "Mesa surfaceless platform: not supported (client extensions lack "
        "EGL_MESA_platform_surfaceless)");
    return false;
  }
  EGLDisplay display =
      eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  return TryCreateContext(display, "Mesa surfaceless platform", out, log);
}

EglSetup CreateEglContext(const std::string& platform) {
  if (platform != "auto" && platform != "device" && platform != "surfaceless") {
    ThrowInputError("RendererOptions", "egl_platform", "\"auto\", \"device\" or \"surfaceless\"",
                    "\"" + platform + "\"");
  }
  const std::string hints =
      "Hints: install Mesa's EGL driver and software rasteriser (Debian/Ubuntu: apt-get install "
      "libegl1 libegl-mesa0 libgl1-mesa-dri) or, on a GPU machine, the vendor's EGL driver "
      "(NVIDIA: libnvidia-egl / the full driver, and make /usr/share/glvnd/egl_vendor.d list it); "
      "choose the platform with RendererOptions::egl_platform (\"device\", \"surfaceless\"); for "
      "the default display set EGL_PLATFORM=surfaceless (or device); EGL_LOG_LEVEL=debug makes "
      "Mesa print why it failed.";
  if (!epoxy_has_egl()) {
    throw std::runtime_error("OffscreenRenderer: libEGL could not be loaded. " + hints);
  }
  // Client extensions (EGL_EXT_client_extensions); null when the library has none.
  const char* client_extensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  eglGetError();

  EglSetup setup;
  std::vector<std::string> log;
  bool ok = false;
  if (platform == "device" || platform == "auto") {
    ok = TryDevicePlatform(client_extensions, &setup, &log);
  }
  if (!ok && (platform == "surfaceless" || platform == "auto")) {
    ok = TrySurfacelessPlatform(client_extensions, &setup, &log);
  }
  if (!ok && platform == "auto") {
    ok = TryCreateContext(eglGetDisplay(EGL_DEFAULT_DISPLAY),
                          "eglGetDisplay(EGL_DEFAULT_DISPLAY) (honours $EGL_PLATFORM)", &setup,
                          &log);
  }
  if (!ok) {
    std::ostringstream msg;
    msg << "OffscreenRenderer: could not create a headless OpenGL 3.3+ core context through EGL "
           "(egl_platform=\""
        << platform << "\"). Tried:";
    for (const std::string& line : log) msg << "\n  - " << line;
    msg << "\n" << hints;
    throw std::runtime_error(msg.str());
  }
  return setup;
}

// ---- OpenGL helpers -----------------------------------------------------------------------------

constexpr const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_clip_from_mesh;
uniform mat4 u_camera_from_mesh;
uniform mat3 u_normal_matrix;
out vec3 v_position;
out vec3 v_normal;
invariant gl_Position;
void main() {
  v_position = (u_camera_from_mesh * vec4(a_position, 1.0)).xyz;
  v_normal = u_normal_matrix * a_normal;
  gl_Position = u_clip_from_mesh * vec4(a_position, 1.0);
}
)";

constexpr const char* kFragmentShader = R"(#version 330 core
in vec3 v_position;
in vec3 v_normal;
uniform vec4 u_rgba;
uniform uint u_id;
uniform vec3 u_to_light;
uniform float u_ambient;
layout(location = 0) out vec4 o_color;
layout(location = 1) out uint o_id;
layout(location = 2) out float o_depth;
void main() {
  float len = length(v_normal);
  vec3 n = len > 1e-12 ? v_normal / len : vec3(0.0, 0.0, -1.0);
  if (!gl_FrontFacing) n = -n;
  float diffuse = max(dot(n, u_to_light), 0.0);
  float shade = clamp(u_ambient + (1.0 - u_ambient) * diffuse, 0.0, 1.0);
  o_color = vec4(u_rgba.rgb * shade, u_rgba.a);
  o_id = u_id;
  o_depth = v_position.z;
}
)";

GLuint CompileShader(GLenum type, const char* source) {
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char info[4096] = {0};
    glGetShaderInfoLog(shader, sizeof(info), nullptr, info);
    glDeleteShader(shader);
    throw std::runtime_error(std::string("OffscreenRenderer: shader compilation failed: ") + info);
  }
  return shader;
}

GLuint LinkProgram() {
  GLuint vs = CompileShader(GL_VERTEX_SHADER, kVertexShader);
  GLuint fs = 0;
  try {
    fs = CompileShader(GL_FRAGMENT_SHADER, kFragmentShader);
  } catch (...) {
    glDeleteShader(vs);
    throw;
  }
  GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = GL_FALSE;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    char info[4096] = {0};
    glGetProgramInfoLog(program, sizeof(info), nullptr, info);
    glDeleteProgram(program);
    throw std::runtime_error(std::string("OffscreenRenderer: shader link failed: ") + info);
  }
  return program;
}

std::string GlString(GLenum name) {
  const GLubyte* s = glGetString(name);
  return s != nullptr ? reinterpret_cast<const char*>(s) : "?";
}

void CheckGl(const char* where) {
  GLenum error = glGetError();
  if (error == GL_NO_ERROR) return;
  std::ostringstream msg;
  msg << "OffscreenRenderer: OpenGL error 0x" << std::hex << error;
  while ((error = glGetError()) != GL_NO_ERROR) msg << ", 0x" << error;
  msg << " in " << where;
  throw std::runtime_error(msg.str());
}

/// OpenGL clip_from_camera for an OpenCV pinhole camera (x right, y down, z forward). Window
/// pixel (i, j) has its centre at (i + 0.5, j + 0.5); we want it to be image pixel (u, v) = (i, j),
/// with GL window row j = image row v (so glReadPixels' first row is the top of the picture):
///   x_ndc = 2 (u + 0.5) / W - 1,  y_ndc = 2 (v + 0.5) / H - 1,  w_clip = z,
///   z_ndc = -1 at z = near and +1 at z = far.
/// The y mapping mirrors the picture relative to GL's bottom-up convention, so triangles that are
/// counter-clockwise seen from the camera become clockwise in window coordinates.
Eigen::Matrix4d ClipFromCamera(const PinholeIntrinsics& k, double near, double far) {
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = 2.0 * k.fx / k.width;
  p(0, 2) = 2.0 * (k.cx + 0.5) / k.width - 1.0;
  p(1, 1) = 2.0 * k.fy / k.height;
  p(1, 2) = 2.0 * (k.cy + 0.5) / k.height - 1.0;
  p(2, 2) = (far + near) / (far - near);
  p(2, 3) = -2.0 * far * near / (far - near);
  p(3, 2) = 1.0;
  return p;
}

Eigen::Vector3f HsvToRgb(float h, float s, float v) {
  const float hh = std::fmod(h, 1.0f) * 6.0f;
  const int sector = static_cast<int>(hh) % 6;
  const float f = hh - std::floor(hh);
  const float p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  switch (sector) {
    case 0:
      return {v, t, p};
    case 1:
      return {q, v, p};
    case 2:
      return {p, v, t};
    case 3:
      return {p, q, v};
    case 4:
      return {t, p, v};
    default:
      return {v, p, q};
  }
}

}  // namespace

// ---- AddRobot -----------------------------------------------------------------------------------

void AddRobot(const RobotModel& model, const KinematicsData& data, RenderScene* scene,
              RobotColoring coloring, bool with_ids, float alpha) {
  IDM_ASSERT(scene != nullptr);
  const auto& links = model.links();
  if (data.world_from_link.size() != links.size()) {
    ThrowInputError("AddRobot", "KinematicsData::world_from_link",
                    ToString(links.size()) + " link poses (one per link of " + model.name() + ")",
                    ToString(data.world_from_link.size()));
  }
  if (with_ids && links.size() > 65535) {
    ThrowInputError("AddRobot", "links", "at most 65535 links for 16-bit ids",
                    ToString(links.size()));
  }
  for (size_t l = 0; l < links.size(); ++l) {
    for (const Visual& visual : links[l].visuals) {
      if (visual.mesh == nullptr || visual.mesh->Empty()) continue;
      MeshInstance instance;
      instance.mesh = visual.mesh;
      instance.world_from_mesh = data.world_from_link[l] * visual.link_from_visual;
      if (coloring == RobotColoring::kPerLink) {
        // Golden-ratio hue steps give well separated colours for neighbouring link indices.
        const float hue = std::fmod(0.08f + 0.618033988749895f * static_cast<float>(l), 1.0f);
        const Eigen::Vector3f rgb = HsvToRgb(hue, 0.65f, 0.95f);
        instance.rgba = Eigen::Vector4f(rgb.x(), rgb.y(), rgb.z(), alpha);
      } else {
        instance.rgba = visual.rgba;
        instance.rgba[3] *= alpha;
      }
      instance.id = with_ids ? static_cast<uint16_t>(l + 1) : 0;
      scene->instances.push_back(std::move(instance));
    }
  }
}

// ---- OffscreenRenderer --------------------------------------------------------------------------

struct OffscreenRenderer::Impl {
  struct GpuMesh {
    std::shared_ptr<const TriangleMesh> mesh;  ///< keeps the pointer (the cache key) alive
    GLuint vao = 0, vbo = 0, ibo = 0;
    GLsizei num_indices = 0;
    Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< bounds centre, mesh frame
  };

  EglSetup egl;
  std::string description;
  GLuint program = 0;
  GLint loc_clip_from_mesh = -1, loc_camera_from_mesh = -1, loc_normal_matrix = -1;
  GLint loc_rgba = -1, loc_id = -1, loc_to_light = -1, loc_ambient = -1;
  GLint max_size = 0;
  GLuint fbo = 0, rb_color = 0, rb_id = 0, rb_depth_z = 0, rb_depth = 0;
  int fbo_width = 0, fbo_height = 0;
  std::unordered_map<const TriangleMesh*, GpuMesh> meshes;

  void MakeCurrent() const {
    if (!eglMakeCurrent(egl.display, EGL_NO_SURFACE, EGL_NO_SURFACE, egl.context)) {
      throw std::runtime_error("OffscreenRenderer: eglMakeCurrent failed (" + LastEglError() + ")");
    }
  }

  void Init(const RendererOptions& options) {
    egl = CreateEglContext(options.egl_platform);
    description =
        GlString(GL_RENDERER) + ", OpenGL " + GlString(GL_VERSION) + " (" + egl.label + ")";
    program = LinkProgram();
    loc_clip_from_mesh = glGetUniformLocation(program, "u_clip_from_mesh");
    loc_camera_from_mesh = glGetUniformLocation(program, "u_camera_from_mesh");
    loc_normal_matrix = glGetUniformLocation(program, "u_normal_matrix");
    loc_rgba = glGetUniformLocation(program, "u_rgba");
    loc_id = glGetUniformLocation(program, "u_id");
    loc_to_light = glGetUniformLocation(program, "u_to_light");
    loc_ambient = glGetUniformLocation(program, "u_ambient");
    GLint max_renderbuffer = 0, max_viewport[2] = {0, 0};
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_renderbuffer);
    glGetIntegerv(GL_MAX_VIEWPORT_DIMS, max_viewport);
    max_size = std::min({max_renderbuffer, max_viewport[0], max_viewport[1]});
    if (options.width > 0 && options.height > 0 && options.width <= max_size &&
        options.height <= max_size) {
      EnsureFramebuffer(options.width, options.height);
    }
    CheckGl("initialisation");
  }

  void DeleteFramebuffer() {
    if (fbo != 0) glDeleteFramebuffers(1, &fbo);
    GLuint rbs[] = {rb_color, rb_id, rb_depth_z, rb_depth};
    for (GLuint rb : rbs) {
      if (rb != 0) glDeleteRenderbuffers(1, &rb);
    }
    fbo = rb_color = rb_id = rb_depth_z = rb_depth = 0;
    fbo_width = fbo_height = 0;
  }

  void EnsureFramebuffer(int width, int height) {
    if (fbo != 0 && width == fbo_width && height == fbo_height) return;
    DeleteFramebuffer();
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    auto attach = [&](GLuint* rb, GLenum format, GLenum attachment) {
      glGenRenderbuffers(1, rb);
      glBindRenderbuffer(GL_RENDERBUFFER, *rb);
      glRenderbufferStorage(GL_RENDERBUFFER, format, width, height);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, attachment, GL_RENDERBUFFER, *rb);
    };
    attach(&rb_color, GL_RGBA8, GL_COLOR_ATTACHMENT0);
    attach(&rb_id, GL_R16UI, GL_COLOR_ATTACHMENT1);
    attach(&rb_depth_z, GL_R32F, GL_COLOR_ATTACHMENT2);
    attach(&rb_depth, GL_DEPTH_COMPONENT32F, GL_DEPTH_ATTACHMENT);
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      DeleteFramebuffer();
      std::ostringstream msg;
      msg << "OffscreenRenderer: framebuffer " << width << "x" << height
          << " (RGBA8 + R16UI + R32F + DEPTH32F) is incomplete, status 0x" << std::hex << status;
      throw std::runtime_error(msg.str());
    }
    fbo_width = width;
    fbo_height = height;
    CheckGl("framebuffer allocation");
  }

  /// Frees meshes whose only owner is the cache (the caller dropped them).
  void EvictUnused() {
    for (auto it = meshes.begin(); it != meshes.end();) {
      if (it->second.mesh.use_count() == 1) {
        DeleteMesh(&it->second);
        it = meshes.erase(it);
      } else {
        ++it;
      }
    }
  }

  static void DeleteMesh(GpuMesh* m) {
    if (m->vao != 0) glDeleteVertexArrays(1, &m->vao);
    if (m->vbo != 0) glDeleteBuffers(1, &m->vbo);
    if (m->ibo != 0) glDeleteBuffers(1, &m->ibo);
    m->vao = m->vbo = m->ibo = 0;
  }

  const GpuMesh& Upload(const std::shared_ptr<const TriangleMesh>& mesh, size_t instance) {
    auto found = meshes.find(mesh.get());
    if (found != meshes.end()) return found->second;

    const TriangleMesh& m = *mesh;
    const size_t nv = m.vertices.size();
    const std::string field = "instances[" + std::to_string(instance) + "].mesh";
    if (!m.normals.empty() && m.normals.size() != nv) {
      ThrowInputError("RenderScene", field, ToString(nv) + " normals (one per vertex) or none",
                      ToString(m.normals.size()));
    }
    for (const auto& t : m.triangles) {
      if (t[0] >= nv || t[1] >= nv || t[2] >= nv) {
        ThrowInputError(
            "RenderScene", field, "vertex indices < " + ToString(nv),
            "triangle (" + ToString(t[0]) + ", " + ToString(t[1]) + ", " + ToString(t[2]) + ")");
      }
    }
    // Interleaved position + normal. Without normals, each triangle gets its own three vertices
    // with the face normal (flat shading).
    std::vector<float> vertex_data;
    std::vector<uint32_t> indices;
    auto push = [&vertex_data](const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
      vertex_data.insert(vertex_data.end(), {p.x(), p.y(), p.z(), n.x(), n.y(), n.z()});
    };
    if (!m.normals.empty()) {
      vertex_data.reserve(nv * 6);
      for (size_t i = 0; i < nv; ++i) push(m.vertices[i], m.normals[i]);
      indices.reserve(m.triangles.size() * 3);
      for (const auto& t : m.triangles) indices.insert(indices.end(), {t[0], t[1], t[2]});
    } else {
      vertex_data.reserve(m.triangles.size() * 18);
      indices.reserve(m.triangles.size() * 3);
      for (const auto& t : m.triangles) {
        const Eigen::Vector3f& a = m.vertices[t[0]];
        const Eigen::Vector3f& b = m.vertices[t[1]];
        const Eigen::Vector3f& c = m.vertices[t[2]];
        Eigen::Vector3f n = (b - a).cross(c - a);
        const float len = n.norm();
        n = len > 0 ? Eigen::Vector3f(n / len) : Eigen::Vector3f::Zero();
        const auto base = static_cast<uint32_t>(indices.size());
        push(a, n);
        push(b, n);
        push(c, n);
        indices.insert(indices.end(), {base, base + 1, base + 2});
      }
    }

    GpuMesh gpu;
    gpu.mesh = mesh;
    gpu.num_indices = static_cast<GLsizei>(indices.size());
    if (nv > 0) {
      Eigen::AlignedBox3f box;
      for (const auto& v : m.vertices) box.extend(v);
      gpu.center = box.center().cast<double>();
    }
    glGenVertexArrays(1, &gpu.vao);
    glBindVertexArray(gpu.vao);
    glGenBuffers(1, &gpu.vbo);
    glBindBuffer(GL_ARRAY_BUFFER, gpu.vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertex_data.size() * sizeof(float)),
                 vertex_data.data(), GL_STATIC_DRAW);
    glGenBuffers(1, &gpu.ibo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, gpu.ibo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER,
                 static_cast<GLsizeiptr>(indices.size() * sizeof(uint32_t)), indices.data(),
                 GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float),
                          reinterpret_cast<const void*>(3 * sizeof(float)));
    glBindVertexArray(0);
    const GLenum error = glGetError();
    if (error != GL_NO_ERROR) {
      DeleteMesh(&gpu);
      std::ostringstream msg;
      msg << "OffscreenRenderer: uploading " << field << " (" << m.NumTriangles()
          << " triangles) failed with OpenGL error 0x" << std::hex << error;
      throw std::runtime_error(msg.str());
    }
    return meshes.emplace(mesh.get(), std::move(gpu)).first->second;
  }

  void Destroy() {
    if (egl.context == EGL_NO_CONTEXT) return;
    if (eglMakeCurrent(egl.display, EGL_NO_SURFACE, EGL_NO_SURFACE, egl.context)) {
      for (auto& entry : meshes) DeleteMesh(&entry.second);
      DeleteFramebuffer();
      if (program != 0) glDeleteProgram(program);
      eglMakeCurrent(egl.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    meshes.clear();
    program = 0;
    eglDestroyContext(egl.display, egl.context);
    ReleaseDisplay(egl.display);
    egl.context = EGL_NO_CONTEXT;
    egl.display = EGL_NO_DISPLAY;
  }
};

OffscreenRenderer::OffscreenRenderer(const RendererOptions& options)
    : impl_(std::make_unique<Impl>()) {
  try {
    impl_->Init(options);
  } catch (...) {
    impl_->Destroy();
    throw;
  }
}

OffscreenRenderer::~OffscreenRenderer() { impl_->Destroy(); }

std::string OffscreenRenderer::DeviceDescription() const { return impl_->description; }

RenderResult OffscreenRenderer::Render(const RenderScene& scene, const Camera& camera) {
  const PinholeIntrinsics& k = camera.intrinsics;
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0) || !(k.fy > 0)) {
    ThrowInputError("OffscreenRenderer::Render", "camera.intrinsics",
                    "positive fx, fy, width and height",
                    "fx " + ToString(k.fx) + ", fy " + ToString(k.fy) + ", " + ToString(k.width) +
                        "x" + ToString(k.height));
  }
  if (k.width > impl_->max_size || k.height > impl_->max_size) {
    ThrowInputError("OffscreenRenderer::Render", "camera.intrinsics",
                    "an image size of at most " + ToString(impl_->max_size) + " px per side",
                    ToString(k.width) + "x" + ToString(k.height));
  }
  if (!(camera.near > 0) || !(camera.far > camera.near)) {
    ThrowInputError("OffscreenRenderer::Render", "camera.near/far", "0 < near < far",
                    "near " + ToString(camera.near) + ", far " + ToString(camera.far));
  }

  Impl& im = *impl_;
  im.MakeCurrent();
  im.EnsureFramebuffer(k.width, k.height);
  im.EvictUnused();

  struct Draw {
    const Impl::GpuMesh* mesh;
    Eigen::Matrix4f clip_from_mesh, camera_from_mesh;
    Eigen::Matrix3f normal_matrix;
    Eigen::Vector4f rgba;
    uint16_t id;
    bool mirrored;
    double center_z;
  };
  const Eigen::Matrix4d clip_from_camera = ClipFromCamera(k, camera.near, camera.far);
  std::vector<Draw> opaque, translucent;
  for (size_t i = 0; i < scene.instances.size(); ++i) {
    const MeshInstance& inst = scene.instances[i];
    if (inst.mesh == nullptr || inst.mesh->Empty() || !(inst.rgba[3] > 0.0f)) continue;
    const Impl::GpuMesh& gpu = im.Upload(inst.mesh, i);
    const Eigen::Matrix4d camera_from_mesh =
        (camera.camera_from_world * inst.world_from_mesh).matrix();
    const Eigen::Matrix3d linear = camera_from_mesh.topLeftCorner<3, 3>();
    Draw d;
    d.mesh = &gpu;
    d.clip_from_mesh = (clip_from_camera * camera_from_mesh).cast<float>();
    d.camera_from_mesh = camera_from_mesh.cast<float>();
    d.normal_matrix = linear.inverse().transpose().cast<float>();
    d.rgba = inst.rgba.cwiseMax(0.0f).cwiseMin(1.0f);
    d.id = inst.id;
    d.mirrored = linear.determinant() < 0;
    d.center_z = (camera_from_mesh * gpu.center.homogeneous()).z();
    (inst.rgba[3] >= 1.0f ? opaque : translucent).push_back(d);
  }
  std::stable_sort(translucent.begin(), translucent.end(),
                   [](const Draw& a, const Draw& b) { return a.center_z > b.center_z; });

  glBindFramebuffer(GL_FRAMEBUFFER, im.fbo);
  glViewport(0, 0, k.width, k.height);
  const GLenum all_buffers[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
  glDrawBuffers(3, all_buffers);
  glDisable(GL_BLEND);
  glDisable(GL_CULL_FACE);
  glDisable(GL_SCISSOR_TEST);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthMask(GL_TRUE);
  const GLfloat background[] = {scene.background_rgb[0], scene.background_rgb[1],
                                scene.background_rgb[2], 1.0f};
  const GLuint zero_id[] = {0, 0, 0, 0};
  const GLfloat zero_depth[] = {0, 0, 0, 0};
  const GLfloat far_depth = 1.0f;
  glClearBufferfv(GL_COLOR, 0, background);
  glClearBufferuiv(GL_COLOR, 1, zero_id);
  glClearBufferfv(GL_COLOR, 2, zero_depth);
  glClearBufferfv(GL_DEPTH, 0, &far_depth);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);

  glUseProgram(im.program);
  Eigen::Vector3f to_light = -scene.light_dir_in_camera;
  to_light = to_light.norm() > 0 ? Eigen::Vector3f(to_light.normalized()) : Eigen::Vector3f::Zero();
  glUniform3fv(im.loc_to_light, 1, to_light.data());
  glUniform1f(im.loc_ambient, std::clamp(scene.ambient, 0.0f, 1.0f));
  auto draw = [&im](const Draw& d) {
    // Outside (counter-clockwise seen from the camera) is clockwise in window space, see
    // ClipFromCamera; a mirroring pose flips it back.
    glFrontFace(d.mirrored ? GL_CCW : GL_CW);
    glUniformMatrix4fv(im.loc_clip_from_mesh, 1, GL_FALSE, d.clip_from_mesh.data());
    glUniformMatrix4fv(im.loc_camera_from_mesh, 1, GL_FALSE, d.camera_from_mesh.data());
    glUniformMatrix3fv(im.loc_normal_matrix, 1, GL_FALSE, d.normal_matrix.data());
    glUniform4fv(im.loc_rgba, 1, d.rgba.data());
    glUniform1ui(im.loc_id, d.id);
    glBindVertexArray(d.mesh->vao);
    glDrawElements(GL_TRIANGLES, d.mesh->num_indices, GL_UNSIGNED_INT, nullptr);
  };
  for (const Draw& d : opaque) draw(d);
  if (!translucent.empty()) {
    // Colour only: translucent geometry is depth-tested against opaque geometry but writes neither
    // the id nor the metric depth attachment. Per instance, a depth-only pass first keeps its
    // nearest surface, which is then blended once (no self-overlap of back faces). The depth
    // buffer it leaves behind is only read by the (nearer, back-to-front) translucent instances
    // that follow.
    const GLenum color_only[] = {GL_COLOR_ATTACHMENT0, GL_NONE, GL_NONE};
    glDrawBuffers(3, color_only);
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ZERO, GL_ONE);
    for (const Draw& d : translucent) {
      glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
      glDepthMask(GL_TRUE);
      glDepthFunc(GL_LESS);
      draw(d);
      glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      glDepthMask(GL_FALSE);
      glDepthFunc(GL_LEQUAL);
      glEnablei(GL_BLEND, 0);
      draw(d);
      glDisablei(GL_BLEND, 0);
    }
    glDepthMask(GL_TRUE);
    glDepthFunc(GL_LESS);
  }
  glBindVertexArray(0);
  CheckGl("Render (draw)");

  RenderResult result;
  result.rgb.create(k.height, k.width, CV_8UC3);
  result.id.create(k.height, k.width, CV_16UC1);
  result.depth.create(k.height, k.width, CV_32FC1);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ROW_LENGTH, 0);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glReadPixels(0, 0, k.width, k.height, GL_BGR, GL_UNSIGNED_BYTE, result.rgb.data);
  glReadBuffer(GL_COLOR_ATTACHMENT1);
  glReadPixels(0, 0, k.width, k.height, GL_RED_INTEGER, GL_UNSIGNED_SHORT, result.id.data);
  glReadBuffer(GL_COLOR_ATTACHMENT2);
  glReadPixels(0, 0, k.width, k.height, GL_RED, GL_FLOAT, result.depth.data);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  CheckGl("Render (read-back)");
  return result;
}

}  // namespace idm::viz
