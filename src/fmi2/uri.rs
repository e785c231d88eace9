//! `fmuResourceLocation`: a `file` URI (RFC 8089) to a local directory path.

use std::path::PathBuf;

/// Why a resource location could not be turned into a path.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UriError {
    /// Not a `file:` URI (or an absolute path).
    #[error(
        "fmuResourceLocation \"{uri}\": expected a file: URI such as file:///abs/path/resources"
    )]
    NotFileUri {
        /// The offending text.
        uri: String,
    },
    /// `file://host/...` with a host other than `localhost`.
    #[error("fmuResourceLocation \"{uri}\": host \"{host}\" is not local")]
    RemoteHost {
        /// The offending text.
        uri: String,
        /// The host part.
        host: String,
    },
    /// A `%` not followed by two hex digits.
    #[error("fmuResourceLocation \"{uri}\": bad percent-encoding at byte {position}")]
    BadEscape {
        /// The offending text.
        uri: String,
        /// Byte offset of the `%`.
        position: usize,
    },
}

/// Convert `file:///abs/path`, `file:/abs/path`, `file://localhost/abs/path` (with optional
/// trailing slash and `%XX` escapes, UTF-8 or not) to a path. A bare absolute path is accepted
/// too, as some hosts pass one.
pub fn resource_path(uri: &str) -> Result<PathBuf, UriError> {
    let not_file = || UriError::NotFileUri {
        uri: uri.to_string(),
    };
    let path_part = if let Some(rest) = strip_prefix_ci(uri, "file:") {
        if let Some(after) = rest.strip_prefix("//") {
            let slash = after.find('/').ok_or_else(not_file)?;
            let host = &after[..slash];
            if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
                return Err(UriError::RemoteHost {
                    uri: uri.to_string(),
                    host: host.to_string(),
                });
            }
            &after[slash..]
        } else if rest.starts_with('/') {
            rest
        } else {
            return Err(not_file());
        }
    } else if uri.starts_with('/') {
        return Ok(PathBuf::from(uri));
    } else {
        return Err(not_file());
    };
    let bytes = percent_decode(path_part).map_err(|position| UriError::BadEscape {
        uri: uri.to_string(),
        position: position + (uri.len() - path_part.len()),
    })?;
    Ok(bytes_to_path(bytes))
}

fn strip_prefix_ci<'a>(s: &'a str, prefix: &str) -> Option<&'a str> {
    (s.len() >= prefix.len() && s[..prefix.len()].eq_ignore_ascii_case(prefix))
        .then(|| &s[prefix.len()..])
}

fn percent_decode(s: &str) -> Result<Vec<u8>, usize> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = |c: u8| (c as char).to_digit(16);
            match (
                b.get(i + 1).and_then(|&c| hex(c)),
                b.get(i + 2).and_then(|&c| hex(c)),
            ) {
                (Some(h), Some(l)) => out.push((h * 16 + l) as u8),
                _ => return Err(i),
            }
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Ok(out)
}

#[cfg(unix)]
fn bytes_to_path(bytes: Vec<u8>) -> PathBuf {
    use std::os::unix::ffi::OsStringExt;
    PathBuf::from(std::ffi::OsString::from_vec(bytes))
}

#[cfg(not(unix))]
fn bytes_to_path(bytes: Vec<u8>) -> PathBuf {
    PathBuf::from(String::from_utf8_lossy(&bytes).into_owned())
}

/// The inverse, for hosts and tests: an absolute path as `file:///…` with reserved bytes
/// percent-encoded.
pub fn path_to_uri(path: &std::path::Path) -> String {
    use std::os::unix::ffi::OsStrExt;
    let mut s = String::from("file://");
    for &c in path.as_os_str().as_bytes() {
        if c.is_ascii_alphanumeric() || b"/-._~".contains(&c) {
            s.push(c as char);
        } else {
            s.push_str(&format!("%{c:02X}"));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forms() {
        let p = PathBuf::from("/tmp/a b/ü/res");
        for u in [
            "file:///tmp/a%20b/%C3%BC/res",
            "file:/tmp/a%20b/%C3%BC/res",
            "file://localhost/tmp/a%20b/%C3%BC/res",
            "FILE:///tmp/a b/ü/res",
            "/tmp/a b/ü/res",
        ] {
            assert_eq!(resource_path(u).unwrap(), p, "{u}");
        }
        assert_eq!(
            resource_path("file:///tmp/x/").unwrap(),
            PathBuf::from("/tmp/x/")
        );
        assert_eq!(resource_path(&path_to_uri(&p)).unwrap(), p);
    }

    #[test]
    fn rejects() {
        assert!(matches!(
            resource_path("http://x/y"),
            Err(UriError::NotFileUri { .. })
        ));
        assert!(matches!(
            resource_path("file://server/share"),
            Err(UriError::RemoteHost { .. })
        ));
        assert!(matches!(
            resource_path("file:///a%2"),
            Err(UriError::BadEscape { position: 9, .. })
        ));
        assert!(resource_path("relative/dir").is_err());
    }
}
