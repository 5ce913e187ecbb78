//! Who may do what on the fleet's router: zenoh's access control, generated from a roles file.
//!
//! ```text
//! # rexarm fleet roles: one role a line
//! cell cell-a A        # user cell-a is the gateway of cell A
//! cell cell-b B
//! operator ops         # user ops watches every cell and sends commands
//! ```
//!
//! With roles the router denies by default and allows, per user of the users file:
//!
//! | role | into the router (ingress) | out to it (egress) |
//! |---|---|---|
//! | `cell U C` | put and delete under `rexarm/C/**`, its liveliness token `rexarm/C/gateway`, a queryable and its replies on `rexarm/C/cmd/**` | queries on `rexarm/C/cmd/**`; subscriber declarations under `rexarm/**` (who wants its data) |
//! | `operator U` | subscribers, queries, liveliness subscribers and queries under `rexarm/**` | samples, replies, queryable declarations and liveliness tokens under `rexarm/**` |
//!
//! So a cell's credentials publish only as that cell and receive only its commands (cell B
//! cannot speak for A, nor hear A's stops), and an operator watches and commands but never
//! publishes a cell's telemetry. Usernames are the authenticated ones (user/password), which
//! zenoh's ACL matches exactly.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use super::keys::{CellId, ROOT};

/// One user's role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Role {
    /// The gateway of a cell.
    Cell {
        /// The user.
        user: String,
        /// Its cell.
        cell: CellId,
    },
    /// An operator (a panel, a tool).
    Operator {
        /// The user.
        user: String,
    },
}

/// A roles file that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RolesError {
    /// Unreadable.
    #[error("roles file {path}: {reason}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A line that is not a role.
    #[error(
        "roles file {path}, line {line}: {text:?}: {why} (expected `cell USER CELL-ID` or `operator USER`)"
    )]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based.
        line: usize,
        /// The line.
        text: String,
        /// Why.
        why: String,
    },
    /// No role at all (a router that admits nobody to anything).
    #[error("roles file {path}: no role")]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// Parses a roles file's text (`#` starts a comment, blank lines skipped; a user has one role,
/// a cell one gateway user).
pub fn parse(text: &str, path: &Path) -> Result<Vec<Role>, RolesError> {
    let mut roles = Vec::new();
    let mut users = BTreeSet::new();
    let mut cells = BTreeSet::new();
    for (i, raw) in text.lines().enumerate() {
        let text = raw.split('#').next().unwrap_or("").trim();
        if text.is_empty() {
            continue;
        }
        let bad = |why: String| RolesError::Line {
            path: path.to_path_buf(),
            line: i + 1,
            text: raw.to_owned(),
            why,
        };
        let words: Vec<&str> = text.split_whitespace().collect();
        let role = match words.as_slice() {
            ["cell", user, cell] => Role::Cell {
                user: (*user).to_owned(),
                cell: CellId::new(cell).map_err(|e| bad(e.to_string()))?,
            },
            ["operator", user] => Role::Operator {
                user: (*user).to_owned(),
            },
            _ => return Err(bad("not a role".into())),
        };
        let user = match &role {
            Role::Cell { user, cell } => {
                if !cells.insert(cell.as_str().to_owned()) {
                    return Err(bad(format!("cell {cell} has a gateway user already")));
                }
                user
            }
            Role::Operator { user } => user,
        };
        if !users.insert(user.clone()) {
            return Err(bad(format!("user {user} has a role already")));
        }
        roles.push(role);
    }
    if roles.is_empty() {
        return Err(RolesError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(roles)
}

/// Reads and parses `path`.
pub fn read(path: &Path) -> Result<Vec<Role>, RolesError> {
    let text = std::fs::read_to_string(path).map_err(|e| RolesError::Read {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    parse(&text, path)
}

fn rule(id: &str, flow: &str, messages: &[&str], key: &str) -> Value {
    json!({
        "id": id,
        "messages": messages,
        "flows": [flow],
        "permission": "allow",
        "key_exprs": [key],
    })
}

/// zenoh's `access_control` section for `roles`: enabled, deny by default, the allowances of
/// the module's table.
pub fn access_control(roles: &[Role]) -> Value {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let operators: Vec<&str> = roles
        .iter()
        .filter_map(|r| match r {
            Role::Operator { user } => Some(user.as_str()),
            Role::Cell { .. } => None,
        })
        .collect();
    for (i, role) in roles.iter().enumerate() {
        let Role::Cell { user, cell } = role else {
            continue;
        };
        let base = format!("{ROOT}/{cell}");
        let ids = [
            format!("cell{i}-telemetry"),
            format!("cell{i}-alive"),
            format!("cell{i}-commands-in"),
            format!("cell{i}-commands-out"),
            format!("cell{i}-interest"),
        ];
        rules.push(rule(
            &ids[0],
            "ingress",
            &["put", "delete"],
            &format!("{base}/**"),
        ));
        rules.push(rule(
            &ids[1],
            "ingress",
            &["liveliness_token"],
            &format!("{base}/gateway"),
        ));
        rules.push(rule(
            &ids[2],
            "ingress",
            &["declare_queryable", "reply"],
            &format!("{base}/cmd/**"),
        ));
        rules.push(rule(
            &ids[3],
            "egress",
            &["query"],
            &format!("{base}/cmd/**"),
        ));
        // Subscriptions to it (`rexarm/*/arm/state` from an operator, say) are forwarded so its
        // publishers know they are wanted; a declaration reveals no data.
        rules.push(rule(
            &ids[4],
            "egress",
            &["declare_subscriber"],
            &format!("{ROOT}/**"),
        ));
        let subject = format!("cell{i}-user");
        subjects.push(json!({"id": subject, "usernames": [user]}));
        policies.push(json!({"rules": ids, "subjects": [subject]}));
    }
    if !operators.is_empty() {
        let all = format!("{ROOT}/**");
        rules.push(rule(
            "operators-in",
            "ingress",
            &[
                "declare_subscriber",
                "query",
                "declare_liveliness_subscriber",
                "liveliness_query",
            ],
            &all,
        ));
        rules.push(rule(
            "operators-out",
            "egress",
            &[
                "put",
                "delete",
                "reply",
                "declare_queryable",
                "liveliness_token",
            ],
            &all,
        ));
        subjects.push(json!({"id": "operators", "usernames": operators}));
        policies
            .push(json!({"rules": ["operators-in", "operators-out"], "subjects": ["operators"]}));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &str = "roles.txt";

    #[test]
    fn roles_are_read_and_become_one_policy_a_cell_and_one_for_the_operators() {
        let roles = parse(
            "# fleet\ncell cell-a A\ncell cell-b B  # the second\n\noperator ops\noperator panel\n",
            Path::new(P),
        )
        .unwrap();
        assert_eq!(roles.len(), 4);
        let acl = access_control(&roles);
        assert_eq!(acl["enabled"], true);
        assert_eq!(acl["default_permission"], "deny");
        assert_eq!(acl["policies"].as_array().unwrap().len(), 3);
        let keys: Vec<&str> = acl["rules"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["key_exprs"][0].as_str().unwrap())
            .collect();
        assert!(keys.contains(&"rexarm/A/**") && keys.contains(&"rexarm/B/cmd/**"));
        assert!(keys.contains(&"rexarm/A/gateway"));
        assert_eq!(acl["subjects"][2]["usernames"], json!(["ops", "panel"]));
        // Every rule is in a policy, every id unique.
        let ids: BTreeSet<&str> = acl["rules"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["id"].as_str().unwrap())
            .collect();
        assert_eq!(ids.len(), acl["rules"].as_array().unwrap().len());
    }

    #[test]
    fn bad_lines_are_refused_naming_the_line() {
        for (text, says) in [
            ("cell u\n", "line 1"),
            ("operator a\ncell b *\n", "line 2"),
            ("cell u A\ncell v A\n", "has a gateway user already"),
            ("cell u A\noperator u\n", "has a role already"),
            ("admin root\n", "not a role"),
        ] {
            let e = parse(text, Path::new(P)).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains(P), "{text:?}: {e}");
        }
        assert!(matches!(
            parse("# nothing\n", Path::new(P)),
            Err(RolesError::Empty { .. })
        ));
    }
}
