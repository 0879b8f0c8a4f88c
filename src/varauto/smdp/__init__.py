"""smdp layer."""
