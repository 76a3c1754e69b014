//! Typed configuration: what `exoarm serve` needs, parsed once at start-up.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::str::FromStr;

use exoarm_control::device::DeviceModel;
use exoarm_control::patient::PatientParams;

/// Everything the application needs to start.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Address to listen on; port 0 picks a free port (tests).
    pub bind: SocketAddr,
    /// SQLite database file; created and migrated if missing.
    pub database_path: PathBuf,
    /// Which simulated devices to host.
    pub sim_devices: SimDevicesSpec,
    /// The simulated patient strapped into each simulated device (or none).
    pub sim_patient: SimPatient,
    /// Origins besides the server's own that may send state-changing requests and open
    /// telemetry WebSockets (e.g. a dashboard served from another host).
    pub allowed_origins: Vec<crate::origin::Origin>,
    /// Real-time scheduling of the loop threads (off by default).
    pub realtime: crate::realtime::RealtimeSettings,
    /// HTTPS or plain HTTP ([`TlsMode::for_bind`]).
    pub tls: TlsMode,
    /// Mark the session cookie `Secure` although this server speaks plain HTTP: behind a
    /// reverse proxy that terminates TLS (under TLS the cookie is always `Secure`).
    pub secure_cookies: bool,
}

/// How the server speaks HTTPS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TlsMode {
    /// Plain HTTP: a loopback bind (one machine, or a reverse proxy in front), the tests.
    Off,
    /// The operator's certificate chain and private key (PEM files).
    Files { cert: PathBuf, key: PathBuf },
    /// A certificate generated on first start and kept in the database's folder
    /// (`tls/self-signed.crt`), its fingerprint printed at start.
    SelfSigned,
}

impl TlsMode {
    /// What `serve` does for `bind`: the given certificate if any; otherwise a self-signed one
    /// on any address other than loopback (a session cookie must never cross a network in
    /// clear), unless `plain_http` says a TLS-terminating proxy is in front.
    pub fn for_bind(
        bind: SocketAddr,
        cert: Option<PathBuf>,
        key: Option<PathBuf>,
        plain_http: bool,
    ) -> Result<Self, String> {
        match (cert, key) {
            (Some(_), Some(_)) if plain_http => {
                Err("--plain-http and --tls-cert/--tls-key exclude each other".into())
            }
            (Some(cert), Some(key)) => Ok(Self::Files { cert, key }),
            (Some(_), None) => Err("--tls-cert needs --tls-key".into()),
            (None, Some(_)) => Err("--tls-key needs --tls-cert".into()),
            (None, None) if plain_http || bind.ip().is_loopback() => Ok(Self::Off),
            (None, None) => Ok(Self::SelfSigned),
        }
    }

    pub fn is_on(&self) -> bool {
        !matches!(self, Self::Off)
    }
}

impl Settings {
    pub const DEFAULT_BIND: &'static str = "127.0.0.1:8080";
    pub const DEFAULT_DATABASE: &'static str = "./exoarm.db";
    pub const DEFAULT_SIM_PATIENT: &'static str = SimPatient::DEFAULT;
}

/// The simulated patient in every simulated device `serve` hosts: a preset of
/// `exoarm_control::patient::PatientParams` (`healthy`, `mild_hemiparesis`,
/// `severe_hemiparesis`, `spastic`), or `none` for an empty device (no arm strapped in).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimPatient {
    preset: Option<&'static str>,
}

impl SimPatient {
    /// A healthy arm in every simulated device.
    pub const DEFAULT: &'static str = "healthy";
    /// The word for an empty device.
    pub const NONE: &'static str = "none";

    /// Empty devices.
    pub fn none() -> Self {
        Self { preset: None }
    }

    /// The preset's name; `None` for empty devices.
    pub fn preset(&self) -> Option<&'static str> {
        self.preset
    }

    /// The preset's parameters; `None` for empty devices.
    pub fn params(&self) -> Option<PatientParams> {
        self.preset.and_then(PatientParams::preset)
    }
}

impl Default for SimPatient {
    fn default() -> Self {
        Self {
            preset: Some(Self::DEFAULT),
        }
    }
}

impl std::fmt::Display for SimPatient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.preset.unwrap_or(Self::NONE))
    }
}

impl FromStr for SimPatient {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s == Self::NONE {
            return Ok(Self::none());
        }
        PatientParams::PRESETS
            .iter()
            .find(|p| **p == s)
            .map(|p| Self { preset: Some(*p) })
            .ok_or_else(|| {
                format!(
                    "`{s}`: unknown patient preset; one of {}, or {}",
                    PatientParams::PRESETS.join(", "),
                    Self::NONE
                )
            })
    }
}

/// How many simulated devices of each model to host: `assiston_arm=N,overconstrained_5dof=M`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimDevicesSpec {
    counts: Vec<(DeviceModel, usize)>,
}

impl SimDevicesSpec {
    /// At most this many devices of one model: each owns a 1 kHz thread on a small server.
    pub const MAX_PER_MODEL: usize = 64;

    pub fn counts(&self) -> &[(DeviceModel, usize)] {
        &self.counts
    }

    /// Stable device ids across restarts: `<model>-<n>`, counted from 1.
    pub fn device_ids(&self) -> Vec<(String, DeviceModel)> {
        let mut ids = Vec::new();
        for &(model, count) in &self.counts {
            for n in 1..=count {
                ids.push((format!("{}-{}", model.as_str().replace('_', "-"), n), model));
            }
        }
        ids
    }
}

impl Default for SimDevicesSpec {
    /// One simulated device of each model (the contract's default).
    fn default() -> Self {
        Self {
            counts: DeviceModel::ALL.iter().map(|&m| (m, 1)).collect(),
        }
    }
}

impl FromStr for SimDevicesSpec {
    type Err = String;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let mut counts: Vec<(DeviceModel, usize)> = Vec::new();
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, n) = part
                .split_once('=')
                .ok_or_else(|| format!("`{part}`: expected MODEL=COUNT"))?;
            let model = DeviceModel::parse(name.trim()).ok_or_else(|| {
                format!("`{name}`: unknown device model (assiston_arm, overconstrained_5dof)")
            })?;
            let n: usize = n
                .trim()
                .parse()
                .map_err(|_| format!("`{n}`: count must be a whole number"))?;
            if n > Self::MAX_PER_MODEL {
                return Err(format!(
                    "{n} devices of {name}: at most {}",
                    Self::MAX_PER_MODEL
                ));
            }
            if counts.iter().any(|(m, _)| *m == model) {
                return Err(format!("`{name}` given twice"));
            }
            counts.push((model, n));
        }
        Ok(Self { counts })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tls_is_on_off_loopback_unless_a_proxy_is_said_to_be_in_front() {
        let loopback: SocketAddr = "127.0.0.1:8080".parse().unwrap();
        let any: SocketAddr = "0.0.0.0:8443".parse().unwrap();
        let lan: SocketAddr = "[fd00::5]:8443".parse().unwrap();
        assert_eq!(
            TlsMode::for_bind(loopback, None, None, false),
            Ok(TlsMode::Off)
        );
        assert_eq!(
            TlsMode::for_bind(any, None, None, false),
            Ok(TlsMode::SelfSigned)
        );
        assert_eq!(
            TlsMode::for_bind(lan, None, None, false),
            Ok(TlsMode::SelfSigned)
        );
        assert_eq!(TlsMode::for_bind(any, None, None, true), Ok(TlsMode::Off));
        let (c, k) = (PathBuf::from("c.pem"), PathBuf::from("k.pem"));
        assert_eq!(
            TlsMode::for_bind(loopback, Some(c.clone()), Some(k.clone()), false),
            Ok(TlsMode::Files {
                cert: c.clone(),
                key: k.clone()
            })
        );
        assert!(TlsMode::for_bind(any, Some(c.clone()), None, false).is_err());
        assert!(TlsMode::for_bind(any, None, Some(k.clone()), false).is_err());
        assert!(TlsMode::for_bind(any, Some(c), Some(k), true).is_err());
    }

    #[test]
    fn parses_the_contract_spec() {
        let spec: SimDevicesSpec = "assiston_arm=2,overconstrained_5dof=0".parse().unwrap();
        let ids = spec.device_ids();
        assert_eq!(ids.len(), 2);
        assert_eq!(ids[0].0, "assiston-arm-1");
        assert_eq!(ids[1].1, DeviceModel::AssistOnArm);
    }

    #[test]
    fn rejects_unknown_models_and_bad_counts() {
        assert!("lokomat=1".parse::<SimDevicesSpec>().is_err());
        assert!("assiston_arm=two".parse::<SimDevicesSpec>().is_err());
        assert!(
            "assiston_arm=1,assiston_arm=2"
                .parse::<SimDevicesSpec>()
                .is_err()
        );
        assert!("assiston_arm=1000".parse::<SimDevicesSpec>().is_err());
    }

    #[test]
    fn sim_patient_is_a_preset_or_none() {
        assert_eq!(SimPatient::default().preset(), Some("healthy"));
        assert!(SimPatient::default().params().is_some());
        let spastic: SimPatient = "spastic".parse().unwrap();
        assert_eq!(spastic.to_string(), "spastic");
        assert!(spastic.params().is_some());
        let none: SimPatient = "none".parse().unwrap();
        assert_eq!(none, SimPatient::none());
        assert!(none.params().is_none());
        assert!("athlete".parse::<SimPatient>().is_err());
        for preset in PatientParams::PRESETS {
            assert!(preset.parse::<SimPatient>().unwrap().params().is_some());
        }
    }
}
