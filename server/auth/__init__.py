"""Who may do what: API keys with roles, and the checks around them.

- `keys`: the key format (``tandem_<id>_<secret>``) and its HMAC digest.
- `secret`: the server secret the digests are keyed with.
- `keyring`: issue, verify, list and revoke keys (over `storage.db.keys`).
- `principal`: who a key stands for, the role groups, what an operator key owns.
- `middleware`: every request under ``/api/`` authenticated first; `limiter`: bad keys per
  address; `dependencies`: the role each route requires.
- `startup`: the secret, the first admin key, the refusal to start exposed.
- `origin`: the operator WebSocket's Origin allow-list; `access_log`: no credential in a log.

docs/security.md has the design and the table of every route's policy.
"""
