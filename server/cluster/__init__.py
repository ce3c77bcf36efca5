"""Several `tandem serve` processes sharing one database and object store.

- `identity`: this server's stable id and the URL clients reach it at.
- `lease`: the lease it renews in the database, and reaping the servers that stopped renewing.
- `forwarding`: a control call for a session another server runs goes to that server.
"""
