"""What stands at the server's doors: the token, the Host/Origin guard and error mapping, the one
safe resolver of user-given file names, and file names in HTTP headers."""
