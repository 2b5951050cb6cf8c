#include "relit/embree_scene.hpp"

#include <cstdio>
#include <cstring>
#include <mutex>
#include <string>

#include "relit/error.hpp"

namespace relit {

namespace {

// The callback may fire on any Embree thread; keep the first message for check().
struct ErrorSink {
    std::mutex mutex;
    std::string first;
};

ErrorSink& sink() {
    static ErrorSink s;
    return s;
}

void on_embree_error(void*, RTCError code, const char* str) {
    std::lock_guard<std::mutex> lock(sink().mutex);
    if (sink().first.empty()) sink().first = "Embree error " + std::to_string(int(code)) + ": " + (str ? str : "");
}

}  // namespace

EmbreeDevice::EmbreeDevice() {
    device_ = rtcNewDevice(nullptr);
    if (!device_)
        throw fail(ErrorKind::Internal, "cannot create an Embree device (error ", int(rtcGetDeviceError(nullptr)), ")");
    rtcSetDeviceErrorFunction(device_, on_embree_error, nullptr);
}

EmbreeDevice::~EmbreeDevice() {
    if (device_) rtcReleaseDevice(device_);
}

void EmbreeDevice::check(const char* what) const {
    const RTCError code = rtcGetDeviceError(device_);
    std::string msg;
    {
        std::lock_guard<std::mutex> lock(sink().mutex);
        msg.swap(sink().first);
    }
    if (code != RTC_ERROR_NONE || !msg.empty())
        throw fail(ErrorKind::Internal, what, ": ", msg.empty() ? "Embree error " + std::to_string(int(code)) : msg);
}

EmbreeScene::EmbreeScene(const EmbreeDevice& device, const Scene& scene) {
    scene_ = rtcNewScene(device.get());
    if (!scene_) device.check("rtcNewScene");
    // Robust traversal: no rays slipping through shared edges (the analytic tests look at every pixel).
    // Context filter functions: shadow rays skip objects that cast no shadow for a light.
    rtcSetSceneFlags(scene_, RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION));
    rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
    try {
        for (size_t i = 0; i < scene.meshes.size(); ++i) {
            const Mesh& m = scene.meshes[i];
            RTCGeometry g = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
            if (!g) device.check("rtcNewGeometry");
            // rtcSetNewGeometryBuffer pads the allocation as Embree's SSE loads require.
            auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                                   3 * sizeof(float), m.positions.size()));
            auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                        3 * sizeof(uint32_t), m.indices.size() / 3));
            if (!v || !idx) {
                rtcReleaseGeometry(g);
                device.check("rtcSetNewGeometryBuffer");
                throw fail(ErrorKind::Internal, "Embree: cannot allocate geometry buffers for mesh '", m.name, "'");
            }
            std::memcpy(v, m.positions.data(), m.positions.size() * sizeof(glm::vec3));
            std::memcpy(idx, m.indices.data(), m.indices.size() * sizeof(uint32_t));
            rtcCommitGeometry(g);
            rtcAttachGeometryByID(scene_, g, unsigned(i));
            rtcReleaseGeometry(g);  // the scene holds its own reference
            device.check("adding a mesh to the Embree scene");
        }
        rtcCommitScene(scene_);
        device.check("building the Embree BVH");
        RTCBounds b;
        rtcGetSceneBounds(scene_, &b);
        lower_ = glm::vec3(b.lower_x, b.lower_y, b.lower_z);
        upper_ = glm::vec3(b.upper_x, b.upper_y, b.upper_z);
        if (scene.meshes.empty()) lower_ = upper_ = glm::vec3(0.0f);
    } catch (...) {
        rtcReleaseScene(scene_);
        scene_ = nullptr;
        throw;
    }
}

EmbreeScene::~EmbreeScene() {
    if (scene_) rtcReleaseScene(scene_);
}

}  // namespace relit
