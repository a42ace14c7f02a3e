"""Small shared helpers: atomic writes, device, seeding, chunking, timing."""
