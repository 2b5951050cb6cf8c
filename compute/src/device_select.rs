//! Which physical device a [`Context`](crate::Context) uses.
//!
//! Kept apart from the Vulkan calls so the rules can be tested on made-up device lists.

use ash::vk;

use crate::error::{Error, Result};

/// Environment variable that picks the device: an index into the list Vulkan reports, or a
/// case-insensitive part of a device name (`RELIT_DEVICE=llvmpipe`, `RELIT_DEVICE=1`).
pub const ENV_VAR: &str = "RELIT_DEVICE";

/// How to choose among the machine's Vulkan devices.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum DeviceSelector {
    /// The fastest kind present: a discrete GPU, then an integrated one, then a virtual one,
    /// then a CPU implementation (lavapipe); the first one Vulkan lists among equals.
    #[default]
    Auto,
    /// The device at this index of `vkEnumeratePhysicalDevices`.
    Index(usize),
    /// The first device whose name contains this text, ignoring case.
    Name(String),
}

impl DeviceSelector {
    /// Reads `RELIT_DEVICE`: unset, empty or `auto` is [`Auto`](Self::Auto), a
    /// number is an [`Index`](Self::Index), anything else a [`Name`](Self::Name).
    pub fn from_env() -> Self {
        match std::env::var(ENV_VAR) {
            Ok(value) => Self::parse(&value),
            Err(_) => Self::Auto,
        }
    }

    /// The same rules as [`from_env`](Self::from_env) applied to a string (a command-line flag).
    pub fn parse(value: &str) -> Self {
        let value = value.trim();
        if value.is_empty() || value.eq_ignore_ascii_case("auto") {
            Self::Auto
        } else if let Ok(index) = value.parse() {
            Self::Index(index)
        } else {
            Self::Name(value.to_owned())
        }
    }
}

/// Kinds of device, fastest first: the order [`DeviceSelector::Auto`] prefers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DeviceKind {
    DiscreteGpu,
    IntegratedGpu,
    VirtualGpu,
    /// A CPU implementation such as Mesa lavapipe (llvmpipe).
    Cpu,
    Other,
}

impl From<vk::PhysicalDeviceType> for DeviceKind {
    fn from(t: vk::PhysicalDeviceType) -> Self {
        match t {
            vk::PhysicalDeviceType::DISCRETE_GPU => Self::DiscreteGpu,
            vk::PhysicalDeviceType::INTEGRATED_GPU => Self::IntegratedGpu,
            vk::PhysicalDeviceType::VIRTUAL_GPU => Self::VirtualGpu,
            vk::PhysicalDeviceType::CPU => Self::Cpu,
            _ => Self::Other,
        }
    }
}

impl DeviceKind {
    fn label(self) -> &'static str {
        match self {
            Self::DiscreteGpu => "discrete GPU",
            Self::IntegratedGpu => "integrated GPU",
            Self::VirtualGpu => "virtual GPU",
            Self::Cpu => "CPU",
            Self::Other => "other",
        }
    }
}

/// What selection needs to know about one physical device.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PhysicalDeviceInfo {
    /// Index in `vkEnumeratePhysicalDevices` order.
    pub index: usize,
    pub name: String,
    pub kind: DeviceKind,
    /// `VkPhysicalDeviceProperties::apiVersion`.
    pub api_version: u32,
    /// Whether some queue family supports compute.
    pub has_compute_queue: bool,
}

impl PhysicalDeviceInfo {
    /// relit needs Vulkan 1.2 and a compute queue; other devices are listed but never chosen.
    pub fn usable(&self) -> bool {
        self.has_compute_queue && self.api_version >= vk::API_VERSION_1_2
    }

    /// One line for logs and errors: `0: llvmpipe (LLVM 15.0.6, 256 bits) [CPU, Vulkan 1.3]`.
    pub fn describe(&self) -> String {
        let mut line = format!(
            "{}: {} [{}, Vulkan {}.{}]",
            self.index,
            self.name,
            self.kind.label(),
            vk::api_version_major(self.api_version),
            vk::api_version_minor(self.api_version),
        );
        if !self.has_compute_queue {
            line.push_str(" (no compute queue)");
        } else if !self.usable() {
            line.push_str(" (older than Vulkan 1.2)");
        }
        line
    }
}

/// Picks a device from `devices` (in enumeration order) and returns its position in the slice.
pub(crate) fn select(devices: &[PhysicalDeviceInfo], selector: &DeviceSelector) -> Result<usize> {
    let available = || devices.iter().map(PhysicalDeviceInfo::describe).collect();
    let not_found = |wanted: String| Error::NoSuchDevice { wanted, available: available() };
    match selector {
        DeviceSelector::Auto => devices
            .iter()
            .enumerate()
            .filter(|(_, d)| d.usable())
            // min_by_key keeps the first of equal keys: enumeration order breaks ties.
            .min_by_key(|(_, d)| d.kind)
            .map(|(i, _)| i)
            .ok_or_else(|| Error::NoUsableDevice { available: available() }),
        DeviceSelector::Index(index) => {
            devices.iter().position(|d| d.index == *index && d.usable()).ok_or_else(|| not_found(index.to_string()))
        }
        DeviceSelector::Name(part) => {
            let part_lower = part.to_lowercase();
            devices.iter().position(|d| d.usable() && d.name.to_lowercase().contains(&part_lower)).ok_or_else(|| not_found(part.clone()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device(index: usize, name: &str, kind: DeviceKind) -> PhysicalDeviceInfo {
        PhysicalDeviceInfo { index, name: name.into(), kind, api_version: vk::API_VERSION_1_3, has_compute_queue: true }
    }

    fn machine() -> Vec<PhysicalDeviceInfo> {
        vec![
            device(0, "llvmpipe (LLVM 15.0.6, 256 bits)", DeviceKind::Cpu),
            device(1, "Intel(R) UHD Graphics 770", DeviceKind::IntegratedGpu),
            device(2, "NVIDIA GeForce RTX 4090", DeviceKind::DiscreteGpu),
            device(3, "AMD Radeon RX 7900", DeviceKind::DiscreteGpu),
        ]
    }

    #[test]
    fn auto_prefers_discrete_then_integrated_then_cpu() {
        let all = machine();
        assert_eq!(select(&all, &DeviceSelector::Auto).unwrap(), 2, "first discrete wins");
        assert_eq!(select(&all[..2], &DeviceSelector::Auto).unwrap(), 1);
        assert_eq!(select(&all[..1], &DeviceSelector::Auto).unwrap(), 0);
    }

    #[test]
    fn auto_skips_unusable_devices() {
        let mut all = machine();
        all[2].api_version = vk::API_VERSION_1_1;
        all[3].has_compute_queue = false;
        assert_eq!(select(&all, &DeviceSelector::Auto).unwrap(), 1);
        assert!(matches!(
            select(&all[2..], &DeviceSelector::Auto),
            Err(Error::NoUsableDevice { available }) if available.len() == 2
        ));
    }

    #[test]
    fn by_index_and_by_case_insensitive_name() {
        let all = machine();
        assert_eq!(select(&all, &DeviceSelector::Index(0)).unwrap(), 0);
        assert_eq!(select(&all, &DeviceSelector::Name("LLVMPIPE".into())).unwrap(), 0);
        assert_eq!(select(&all, &DeviceSelector::Name("radeon".into())).unwrap(), 3);
    }

    #[test]
    fn unknown_device_error_lists_every_device() {
        let all = machine();
        for selector in [DeviceSelector::Index(7), DeviceSelector::Name("no-such-gpu".into())] {
            let err = select(&all, &selector).unwrap_err();
            let message = err.to_string();
            assert!(matches!(err, Error::NoSuchDevice { .. }), "{message}");
            for d in &all {
                assert!(message.contains(&d.name), "{message} should list {}", d.name);
            }
        }
    }

    #[test]
    fn parse_rules() {
        assert_eq!(DeviceSelector::parse(""), DeviceSelector::Auto);
        assert_eq!(DeviceSelector::parse("Auto"), DeviceSelector::Auto);
        assert_eq!(DeviceSelector::parse(" 1 "), DeviceSelector::Index(1));
        assert_eq!(DeviceSelector::parse("llvm"), DeviceSelector::Name("llvm".into()));
    }
}
