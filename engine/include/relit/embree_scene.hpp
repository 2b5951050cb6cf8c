// Move-only owners of an Embree device and a committed scene built from a relit::Scene.
// Geometry i is mesh i (object id i + 1). Used by the baker now and by shadow queries later.
#pragma once

#include <embree3/rtcore.h>

#include "relit/scene.hpp"

namespace relit {

class EmbreeDevice {
public:
    // Creates the device and installs the error callback straight away, so no Embree
    // error goes unreported (Embree tutorials). Throws Error(Internal) on failure.
    EmbreeDevice();
    ~EmbreeDevice();
    EmbreeDevice(EmbreeDevice&& o) noexcept : device_(o.device_) { o.device_ = nullptr; }
    EmbreeDevice& operator=(EmbreeDevice&&) = delete;
    EmbreeDevice(const EmbreeDevice&) = delete;
    EmbreeDevice& operator=(const EmbreeDevice&) = delete;

    RTCDevice get() const { return device_; }
    // Throws Error(Internal) with `what` if the device has a pending error.
    void check(const char* what) const;

private:
    RTCDevice device_ = nullptr;
};

class EmbreeScene {
public:
    EmbreeScene(const EmbreeDevice& device, const Scene& scene);
    ~EmbreeScene();
    EmbreeScene(EmbreeScene&& o) noexcept : scene_(o.scene_) { o.scene_ = nullptr; }
    EmbreeScene& operator=(EmbreeScene&&) = delete;
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    RTCScene get() const { return scene_; }
    // World-space bounds of everything in the scene.
    glm::vec3 lower() const { return lower_; }
    glm::vec3 upper() const { return upper_; }

private:
    RTCScene scene_ = nullptr;
    glm::vec3 lower_{0.0f}, upper_{0.0f};
};

}  // namespace relit
