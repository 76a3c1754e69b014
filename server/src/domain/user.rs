use std::fmt;

/// A login name: 3–64 characters of letters, digits, `.`, `_`, `-`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Username(String);

impl Username {
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        if !(3..=64).contains(&s.chars().count()) {
            return Err("must be 3 to 64 characters".into());
        }
        if !s
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
        {
            return Err("may contain only letters, digits, '.', '_' and '-'".into());
        }
        Ok(Self(s.to_owned()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// A password as typed: at least 12 characters (OWASP ASVS 2.1.1), at most 128.
pub struct Password(String);

impl Password {
    pub const MIN_CHARS: usize = 12;

    pub fn parse(s: &str) -> Result<Self, String> {
        let n = s.chars().count();
        if n < Self::MIN_CHARS {
            return Err(format!("must be at least {} characters", Self::MIN_CHARS));
        }
        if n > 128 {
            return Err("must be at most 128 characters".into());
        }
        Ok(Self(s.to_owned()))
    }

    pub fn expose(&self) -> &str {
        &self.0
    }
}

/// A stored password: argon2id's PHC string. Made only by `auth::password::hash`, so the
/// database layer stores hashes and never sees (or hashes) a password.
#[derive(Clone, PartialEq, Eq)]
pub struct PasswordHash(String);

impl PasswordHash {
    /// Wraps a PHC string `auth::password` made.
    pub(crate) fn from_phc(phc: String) -> Self {
        Self(phc)
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Debug for PasswordHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("PasswordHash(***)")
    }
}

impl fmt::Debug for Password {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Password(***)")
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, utoipa::ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum Role {
    /// Patients, sessions, device control, telemetry.
    Therapist,
    /// Read patients, sessions, reports and telemetry; no device control.
    Clinician,
    /// Users, plus everything.
    Admin,
}

impl Role {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "therapist" => Some(Self::Therapist),
            "clinician" => Some(Self::Clinician),
            "admin" => Some(Self::Admin),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Therapist => "therapist",
            Self::Clinician => "clinician",
            Self::Admin => "admin",
        }
    }

    /// May manage users and read the audit log.
    pub fn is_admin(self) -> bool {
        self == Self::Admin
    }

    /// May create and change patients, sessions and exercises and command devices.
    pub fn can_operate(self) -> bool {
        matches!(self, Self::Therapist | Self::Admin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usernames_are_checked() {
        assert!(Username::parse("ab").is_err());
        assert!(Username::parse("anna smith").is_err());
        assert_eq!(Username::parse(" anna.s ").unwrap().as_str(), "anna.s");
    }

    #[test]
    fn short_passwords_are_refused_and_never_printed() {
        assert!(Password::parse("short").is_err());
        let p = Password::parse("correct horse battery").unwrap();
        assert_eq!(format!("{p:?}"), "Password(***)");
    }

    #[test]
    fn only_therapists_and_admins_operate() {
        assert!(Role::Therapist.can_operate());
        assert!(Role::Admin.can_operate());
        assert!(!Role::Clinician.can_operate());
        assert_eq!(Role::parse("clinician"), Some(Role::Clinician));
        assert_eq!(Role::parse("root"), None);
    }
}
