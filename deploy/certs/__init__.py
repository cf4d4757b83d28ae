"""``zswarm certs``: a swarm's CA, an identity per process and its router's config (:mod:`.make`);
docs/security.md."""
