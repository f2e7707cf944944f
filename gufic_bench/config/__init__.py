"""From files to validated, frozen configuration: the contact-model library, the scene an engine
builds, the task a controller gets, a scenario file as both, and the start pose's IK."""
