"""Deployment: the launcher (one OS process per agent, the world, an embedded router), its results,
and the files to run agents per container or per robot (see README "Deploy")."""
