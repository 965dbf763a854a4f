//! The private certificate authority of one run: made when the run
//! starts, its key kept in the orchestrator's memory alone, it signs one
//! certificate per agent (common name `a<i>`) and one for the
//! orchestrator. A zenoh session of the run accepts only peers with a
//! certificate it signed, so nothing from another run, or from anyone
//! without the run's credentials, gets through the handshake.

use anyhow::{Context as _, Result};
use node::protocol::Credentials;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};

pub use node::protocol::{ORCHESTRATOR, agent_name};

/// A run's authority.
pub struct RunCa {
    issuer: CertifiedIssuer<'static, KeyPair>,
}

impl std::fmt::Debug for RunCa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RunCa")
    }
}

impl RunCa {
    /// A new authority, for `run` (its prefix, in the authority's name).
    pub fn new(run: &str) -> Result<Self> {
        let key = KeyPair::generate().context("cannot make the run's authority key")?;
        let mut p = CertificateParams::new(Vec::<String>::new())?;
        p.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        p.distinguished_name
            .push(DnType::CommonName, format!("cpsgd run {run}"));
        p.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let issuer = CertifiedIssuer::self_signed(p, key)
            .context("cannot make the run's certificate authority")?;
        Ok(Self { issuer })
    }

    /// Credentials for the session named `name` (its certificate's
    /// common name, also its subject alternative name).
    pub fn issue(&self, name: &str) -> Result<Credentials> {
        let key = KeyPair::generate().context("cannot make a key")?;
        let mut p = CertificateParams::new(vec![name.to_string()])?;
        p.distinguished_name.push(DnType::CommonName, name);
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let cert = p
            .signed_by(&key, &self.issuer)
            .with_context(|| format!("cannot sign the certificate of {name}"))?;
        Ok(Credentials {
            ca: self.issuer.pem(),
            cert: cert.pem(),
            key: key.serialize_pem(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_authority_issues_distinct_credentials_under_one_root() {
        let ca = RunCa::new("test_").unwrap();
        let (a, b) = (ca.issue("a0").unwrap(), ca.issue("a1").unwrap());
        assert_eq!(a.ca, b.ca);
        assert!(a.ca.starts_with("-----BEGIN CERTIFICATE-----"));
        assert!(a.key.starts_with("-----BEGIN PRIVATE KEY-----"));
        assert_ne!(a.cert, b.cert);
        assert_ne!(a.key, b.key);
        let other = RunCa::new("other_").unwrap().issue("a0").unwrap();
        assert_ne!(other.ca, a.ca);
    }
}
