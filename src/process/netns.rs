//! Two hosts on this machine: network namespaces joined by a veth pair, for what crosses a
//! network (the bench's Zenoh round trip across a veth, the tests of teleoperation between a
//! robot's and an operator's machine). Made with iproute2's `ip` (root), deleted on drop.

use std::process::Command;

/// Why the hosts could not be made or changed.
#[derive(Debug, thiserror::Error)]
pub enum HostsError {
    /// `ip` could not be run (iproute2 missing).
    #[error("running `ip`: {0}")]
    Run(#[source] std::io::Error),
    /// `ip` refused (not root, a name taken): its arguments and its stderr.
    #[error("ip {args}: {stderr}")]
    Refused { args: String, stderr: String },
}

/// Two network namespaces, `robot` at `{subnet}.1` and `operator` at `{subnet}.2` (/24), joined
/// by a veth pair whose robot end can be cut and restored; both deleted on drop (and with
/// them the pair).
#[derive(Debug)]
pub struct Hosts {
    /// The robot's namespace.
    pub robot: String,
    /// The operator's namespace.
    pub operator: String,
    robot_link: String,
    subnet: String,
}

fn ip(args: &[&str]) -> Result<(), HostsError> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(HostsError::Run)?;
    if out.status.success() {
        return Ok(());
    }
    Err(HostsError::Refused {
        args: args.join(" "),
        stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
    })
}

impl Hosts {
    /// Makes the two namespaces, named after `tag` and this process (so that two runs on one
    /// machine do not collide), on `subnet` (three octets, e.g. `10.201.0`: a range nothing
    /// else on the machine routes, since the namespaces have only their own links).
    pub fn new(tag: &str, subnet: &str) -> Result<Self, HostsError> {
        let id = std::process::id() % 100_000;
        // Interface names have at most 15 characters: the tag's first four, a side, the id.
        let short: String = tag.chars().take(4).collect();
        let hosts = Self {
            robot: format!("{tag}-r{id}"),
            operator: format!("{tag}-o{id}"),
            robot_link: format!("{short}r{id}"),
            subnet: subnet.to_string(),
        };
        let operator_link = format!("{short}o{id}");
        ip(&["netns", "add", &hosts.robot])?;
        ip(&["netns", "add", &hosts.operator])?;
        ip(&[
            "link",
            "add",
            &hosts.robot_link,
            "type",
            "veth",
            "peer",
            "name",
            &operator_link,
        ])?;
        ip(&["link", "set", &hosts.robot_link, "netns", &hosts.robot])?;
        ip(&["link", "set", &operator_link, "netns", &hosts.operator])?;
        for (ns, link, addr) in [
            (&hosts.robot, &hosts.robot_link, hosts.robot_addr()),
            (&hosts.operator, &operator_link, hosts.operator_addr()),
        ] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", link])?;
            ip(&["-n", ns, "link", "set", link, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(hosts)
    }

    /// The robot host's address.
    pub fn robot_addr(&self) -> String {
        format!("{}.1", self.subnet)
    }

    /// The operator host's address.
    pub fn operator_addr(&self) -> String {
        format!("{}.2", self.subnet)
    }

    /// The words that run a command on host `ns`: `ip netns exec NS`.
    pub fn exec(ns: &str) -> [&str; 4] {
        ["ip", "netns", "exec", ns]
    }

    /// Cuts (`false`) or restores the robot's end of the link.
    pub fn link(&self, up: bool) -> Result<(), HostsError> {
        let state = if up { "up" } else { "down" };
        ip(&["-n", &self.robot, "link", "set", &self.robot_link, state])
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in [&self.robot, &self.operator] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}
