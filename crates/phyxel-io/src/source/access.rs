//! Who may send to a source (docs/sources.md#on-a-show-network): an allow
//! list of addresses and networks, checked on each datagram's or
//! connection's sender before a byte of it is parsed, and the words a
//! source says at start about who can reach it.

use std::net::{IpAddr, SocketAddr, ToSocketAddrs};

use ipnet::IpNet;

/// The senders a source takes input from; `None` in a spec: anyone who can reach the port.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AllowList {
    /// Empty: anyone.
    nets: Vec<IpNet>,
    /// The entries as the user wrote them, for messages.
    written: Vec<String>,
}

impl AllowList {
    /// Anyone may send.
    pub fn anyone() -> AllowList {
        AllowList::default()
    }

    /// Read an allow list: addresses (`192.168.1.20`, `::1`), networks
    /// (`192.168.10.0/24`, `fe80::/10`) or host names (`localhost`,
    /// resolved once, now). An empty list would let no one in and is refused.
    pub fn parse(entries: &[String]) -> Result<AllowList, String> {
        if entries.is_empty() {
            return Err("an empty allow list lets no one send: leave `allow` out to take anyone".into());
        }
        let mut nets = Vec::new();
        for e in entries {
            let e = e.trim();
            if let Ok(ip) = e.parse::<IpAddr>() {
                nets.push(IpNet::from(ip.to_canonical()));
            } else if let Ok(net) = e.parse::<IpNet>() {
                nets.push(net.trunc());
            } else if !e.is_empty() && !e.contains(['/', ' ']) {
                // a host name: every address it has now
                let found: Vec<SocketAddr> = (e, 0).to_socket_addrs().map(Iterator::collect).unwrap_or_default();
                if found.is_empty() {
                    return Err(format!("`{e}` in the allow list is neither an address (192.168.1.20, ::1), a network (192.168.10.0/24) nor a host name that resolves"));
                }
                nets.extend(found.iter().map(|a| IpNet::from(a.ip().to_canonical())));
            } else {
                return Err(format!(
                    "`{e}` in the allow list is neither an address (192.168.1.20, ::1) nor a network (192.168.10.0/24)"
                ));
            }
        }
        Ok(AllowList { nets, written: entries.iter().map(|e| e.trim().to_string()).collect() })
    }

    /// Whether `ip` may send (an IPv4 sender seen through an IPv6 socket counts as IPv4).
    pub fn admits(&self, ip: IpAddr) -> bool {
        let ip = ip.to_canonical();
        self.nets.is_empty() || self.nets.iter().any(|n| n.contains(&ip))
    }

    pub fn is_anyone(&self) -> bool {
        self.nets.is_empty()
    }

    /// `anyone`, or the entries as written.
    pub fn describe(&self) -> String {
        if self.nets.is_empty() {
            "anyone".into()
        } else {
            self.written.join(", ")
        }
    }
}

/// Where a socket bound to `local` can be reached from, in words, with the
/// safer address to use where it is every interface.
pub fn reach(local: SocketAddr) -> String {
    let ip = local.ip();
    if ip.is_unspecified() {
        let one = if ip.is_ipv4() { format!("127.0.0.1:{}", local.port()) } else { format!("[::1]:{}", local.port()) };
        format!("every interface ({local}): anyone who can reach this machine can send; for this machine alone, listen on {one}")
    } else if ip.is_loopback() {
        format!("this machine only ({local})")
    } else {
        format!("the interface {ip} only ({local})")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn list(e: &[&str]) -> AllowList {
        AllowList::parse(&e.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap()
    }

    #[test]
    fn addresses_networks_and_mapped_senders() {
        let a = list(&["127.0.0.1", "192.168.10.0/24", "::1"]);
        assert!(a.admits("127.0.0.1".parse().unwrap()));
        assert!(!a.admits("127.0.0.2".parse().unwrap()));
        assert!(a.admits("192.168.10.77".parse().unwrap()));
        assert!(!a.admits("192.168.11.1".parse().unwrap()));
        assert!(a.admits("::1".parse().unwrap()));
        assert!(a.admits("::ffff:127.0.0.1".parse().unwrap()), "IPv4 through an IPv6 socket");
        assert!(!a.admits("::2".parse().unwrap()));
        assert_eq!(a.describe(), "127.0.0.1, 192.168.10.0/24, ::1");
        assert!(AllowList::anyone().admits("10.1.2.3".parse().unwrap()));
        // a network written with host bits is the network
        assert!(list(&["10.0.0.7/8"]).admits("10.200.0.1".parse().unwrap()));
        assert!(list(&["localhost"]).admits("127.0.0.1".parse().unwrap()));
    }

    #[test]
    fn what_is_not_an_address_is_refused_by_name() {
        let e = AllowList::parse(&["192.168.10.0/33".into()]).unwrap_err();
        assert!(e.contains("`192.168.10.0/33`"), "{e}");
        let e = AllowList::parse(&["no-such-host.invalid".into()]).unwrap_err();
        assert!(e.contains("`no-such-host.invalid`"), "{e}");
        assert!(AllowList::parse(&[]).unwrap_err().contains("no one"));
    }

    #[test]
    fn reach_names_every_interface_and_the_safer_address() {
        let r = reach("0.0.0.0:9000".parse().unwrap());
        assert!(r.starts_with("every interface") && r.contains("127.0.0.1:9000"), "{r}");
        assert!(reach("127.0.0.1:9000".parse().unwrap()).starts_with("this machine only"));
        assert!(reach("192.168.1.5:9000".parse().unwrap()).contains("192.168.1.5 only"));
    }
}
