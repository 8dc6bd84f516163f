# Run by cpack on the staged tree before it becomes the package (CPACK_PRE_BUILD_SCRIPTS).

# Without dpkg-shlibdeps CPack leaves the libraries out of Depends without a word: a package that installs
# and then cannot start.
find_program(HANDEYE_DPKG_SHLIBDEPS dpkg-shlibdeps)
if(NOT HANDEYE_DPKG_SHLIBDEPS)
  message(FATAL_ERROR "dpkg-shlibdeps not found (Debian: package dpkg-dev): the package's Depends would lack "
                      "the libraries handeyed needs")
endif()

# The configuration holds the Epson password: never world-readable, not even between dpkg unpacking it
# and postinst giving it the service's group.
file(CHMOD "${CPACK_TEMPORARY_DIRECTORY}/etc/handeyed/handeyed.toml" PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ)
