//! RELIT_DEVICE through the environment. The only test binary that changes the environment, and
//! with a single test, so nothing else reads it meanwhile (other tests pass explicit selectors or
//! run in other processes).

use relit_compute::{Context, DeviceSelector, Error};

#[test]
fn relit_device_selects_by_name_and_index_and_rejects_unknown_names() {
    // SAFETY of set_var: this is the only thread of this process touching the environment.
    std::env::set_var("RELIT_DEVICE", "no-such-gpu-xyz");
    assert_eq!(DeviceSelector::from_env(), DeviceSelector::Name("no-such-gpu-xyz".into()));
    let err = Context::from_env().unwrap_err();
    let message = err.to_string();
    let Error::NoSuchDevice { wanted, available } = err else { panic!("wrong error: {message}") };
    assert_eq!(wanted, "no-such-gpu-xyz");
    assert!(!available.is_empty(), "the error lists the devices");
    assert!(message.contains("no-such-gpu-xyz") && message.contains(&available[0]), "{message}");

    // The device Auto picks can be chosen by index and by any case of part of its name.
    std::env::remove_var("RELIT_DEVICE");
    let auto = Context::new(DeviceSelector::Auto).unwrap();
    let index = auto.device_info().index;
    let name = auto.device_name().to_owned();
    println!("devices: {available:?}; auto chose {}", auto.describe());
    drop(auto);
    std::env::set_var("RELIT_DEVICE", index.to_string());
    assert_eq!(Context::from_env().unwrap().device_name(), name);
    std::env::remove_var("RELIT_DEVICE");
    let part: String = name.chars().take(4).collect::<String>().to_uppercase();
    assert_eq!(Context::new(DeviceSelector::Name(part)).unwrap().device_name(), name);
    let err = Context::new(DeviceSelector::Index(999)).unwrap_err();
    assert!(matches!(err, Error::NoSuchDevice { ref wanted, .. } if wanted == "999"), "{err}");
}
