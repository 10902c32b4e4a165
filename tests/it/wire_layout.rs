//! The C header `devices/telerun_device.h` and telerun's `#[repr(C)]` payloads agree: a C
//! program compiled against the header prints every struct's size and field offsets, and they
//! must equal Rust's.

use std::mem::{offset_of, size_of};
use std::process::Command;

use telerun::shm::wire::{DeviceForce, DevicePose, RobotCommandMsg, RobotStateMsg};

const PROGRAM: &str = r#"
#include <stddef.h>
#include <stdio.h>
#include "telerun_device.h"
#define F(T, f) printf(#T "." #f " %zu\n", offsetof(T, f));
int main(void) {
    printf("DevicePose %zu\n", sizeof(telerun_DevicePose));
    F(telerun_DevicePose, seq) F(telerun_DevicePose, stamp_ns) F(telerun_DevicePose, position)
    F(telerun_DevicePose, velocity) F(telerun_DevicePose, buttons) F(telerun_DevicePose, flags)
    printf("DeviceForce %zu\n", sizeof(telerun_DeviceForce));
    F(telerun_DeviceForce, seq) F(telerun_DeviceForce, pose_seq) F(telerun_DeviceForce, stamp_ns)
    F(telerun_DeviceForce, force) F(telerun_DeviceForce, enable) F(telerun_DeviceForce, reserved)
    printf("RobotCommand %zu\n", sizeof(telerun_RobotCommand));
    F(telerun_RobotCommand, seq) F(telerun_RobotCommand, q_d) F(telerun_RobotCommand, enabled)
    F(telerun_RobotCommand, joints)
    printf("RobotState %zu\n", sizeof(telerun_RobotState));
    F(telerun_RobotState, seq) F(telerun_RobotState, t) F(telerun_RobotState, joints)
    F(telerun_RobotState, feet) F(telerun_RobotState, q_a) F(telerun_RobotState, qd_a)
    F(telerun_RobotState, q_u) F(telerun_RobotState, qd_u) F(telerun_RobotState, tau_j)
    F(telerun_RobotState, energy) F(telerun_RobotState, base) F(telerun_RobotState, foot) F(telerun_RobotState, com)
    F(telerun_RobotState, spatial) F(telerun_RobotState, status)
    return 0;
}
"#;

#[test]
fn the_c_header_matches_the_rust_payloads() {
    let dir = std::env::temp_dir().join(format!("telerun-wire-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let source = dir.join("layout.c");
    let binary = dir.join("layout");
    std::fs::write(&source, PROGRAM).unwrap();
    let include = concat!(env!("CARGO_MANIFEST_DIR"), "/devices");
    let status = Command::new("cc")
        .args(["-std=c99", "-Wall", "-Werror", "-I", include, "-o"])
        .arg(&binary)
        .arg(&source)
        .status()
        .expect("a C compiler (cc)");
    assert!(status.success(), "the header does not compile");
    let output = Command::new(&binary).output().unwrap();
    let c = String::from_utf8(output.stdout).unwrap();
    let rust = [
        format!("DevicePose {}", size_of::<DevicePose>()),
        format!("telerun_DevicePose.seq {}", offset_of!(DevicePose, seq)),
        format!(
            "telerun_DevicePose.stamp_ns {}",
            offset_of!(DevicePose, stamp_ns)
        ),
        format!(
            "telerun_DevicePose.position {}",
            offset_of!(DevicePose, position)
        ),
        format!(
            "telerun_DevicePose.velocity {}",
            offset_of!(DevicePose, velocity)
        ),
        format!(
            "telerun_DevicePose.buttons {}",
            offset_of!(DevicePose, buttons)
        ),
        format!("telerun_DevicePose.flags {}", offset_of!(DevicePose, flags)),
        format!("DeviceForce {}", size_of::<DeviceForce>()),
        format!("telerun_DeviceForce.seq {}", offset_of!(DeviceForce, seq)),
        format!(
            "telerun_DeviceForce.pose_seq {}",
            offset_of!(DeviceForce, pose_seq)
        ),
        format!(
            "telerun_DeviceForce.stamp_ns {}",
            offset_of!(DeviceForce, stamp_ns)
        ),
        format!(
            "telerun_DeviceForce.force {}",
            offset_of!(DeviceForce, force)
        ),
        format!(
            "telerun_DeviceForce.enable {}",
            offset_of!(DeviceForce, enable)
        ),
        format!(
            "telerun_DeviceForce.reserved {}",
            offset_of!(DeviceForce, reserved)
        ),
        format!("RobotCommand {}", size_of::<RobotCommandMsg>()),
        format!(
            "telerun_RobotCommand.seq {}",
            offset_of!(RobotCommandMsg, seq)
        ),
        format!(
            "telerun_RobotCommand.q_d {}",
            offset_of!(RobotCommandMsg, q_d)
        ),
        format!(
            "telerun_RobotCommand.enabled {}",
            offset_of!(RobotCommandMsg, enabled)
        ),
        format!(
            "telerun_RobotCommand.joints {}",
            offset_of!(RobotCommandMsg, joints)
        ),
        format!("RobotState {}", size_of::<RobotStateMsg>()),
        format!("telerun_RobotState.seq {}", offset_of!(RobotStateMsg, seq)),
        format!("telerun_RobotState.t {}", offset_of!(RobotStateMsg, t)),
        format!(
            "telerun_RobotState.joints {}",
            offset_of!(RobotStateMsg, joints)
        ),
        format!(
            "telerun_RobotState.feet {}",
            offset_of!(RobotStateMsg, feet)
        ),
        format!("telerun_RobotState.q_a {}", offset_of!(RobotStateMsg, q_a)),
        format!(
            "telerun_RobotState.qd_a {}",
            offset_of!(RobotStateMsg, qd_a)
        ),
        format!("telerun_RobotState.q_u {}", offset_of!(RobotStateMsg, q_u)),
        format!(
            "telerun_RobotState.qd_u {}",
            offset_of!(RobotStateMsg, qd_u)
        ),
        format!(
            "telerun_RobotState.tau_j {}",
            offset_of!(RobotStateMsg, tau_j)
        ),
        format!(
            "telerun_RobotState.energy {}",
            offset_of!(RobotStateMsg, energy)
        ),
        format!(
            "telerun_RobotState.base {}",
            offset_of!(RobotStateMsg, base)
        ),
        format!(
            "telerun_RobotState.foot {}",
            offset_of!(RobotStateMsg, foot)
        ),
        format!("telerun_RobotState.com {}", offset_of!(RobotStateMsg, com)),
        format!(
            "telerun_RobotState.spatial {}",
            offset_of!(RobotStateMsg, spatial)
        ),
        format!(
            "telerun_RobotState.status {}",
            offset_of!(RobotStateMsg, status)
        ),
    ];
    assert_eq!(c.lines().collect::<Vec<_>>(), rust);
    // The sizes the protocol documents, summed by hand: a command 8 + 12·8 + 4 + 4; a state
    // 8 + 8 + 4 + 4 + 5·12·8 + 8 + 8·8 + 4·11·8 + 4·8 + 17·8 + 8.
    assert_eq!(
        [
            size_of::<DevicePose>(),
            size_of::<DeviceForce>(),
            size_of::<RobotCommandMsg>(),
            size_of::<RobotStateMsg>()
        ],
        [72, 56, 112, 1104]
    );
    std::fs::remove_dir_all(&dir).ok();
}
