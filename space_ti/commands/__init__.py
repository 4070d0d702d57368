"""Subcommands of `space-ti`; shared argument groups live in `common`."""
