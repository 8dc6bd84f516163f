# The service packaging: the unit, its system user and the default configuration, installed by
# `cmake --install`, and the tests that check them (systemd-analyze verify and security, an install into
# a DESTDIR, the default configuration through handeyed --check-config).
#
# The unit names the binary, the configuration and the documentation by absolute path. They follow the
# prefix of the install, not only the configured one: cmake --install --prefix, and CPack, which installs
# this tree under /usr for the Debian package whatever it was configured for (top-level CMakeLists.txt).
# The directories of the unit and of the sysusers.d file are chosen at configure time.

# Where systemd looks for units, users and tmpfiles. For the prefix /usr they are the distribution's
# (pkg-config systemd: /lib/systemd/system and /usr/lib/sysusers.d on Debian 12); for any other prefix
# they are under it (systemd also reads /usr/local/lib/{systemd/system,sysusers.d}). A packager may set
# them outright.
set(HANDEYE_SYSTEMD_UNITDIR "" CACHE PATH "Where the unit is installed (empty: from the prefix)")
set(HANDEYE_SYSUSERSDIR "" CACHE PATH "Where the sysusers.d file is installed (empty: from the prefix)")
set(unitdir lib/systemd/system)
set(sysusersdir lib/sysusers.d)
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  find_package(PkgConfig REQUIRED)
  pkg_get_variable(pc_unitdir systemd systemdsystemunitdir)
  pkg_get_variable(pc_sysusersdir systemd sysusersdir)
  if(pc_unitdir)
    set(unitdir ${pc_unitdir})
  endif()
  if(pc_sysusersdir)
    set(sysusersdir ${pc_sysusersdir})
  endif()
endif()
if(HANDEYE_SYSTEMD_UNITDIR)
  set(unitdir ${HANDEYE_SYSTEMD_UNITDIR})
endif()
if(HANDEYE_SYSUSERSDIR)
  set(sysusersdir ${HANDEYE_SYSUSERSDIR})
endif()

# The configuration directory at configure time, for the tests below: /etc/handeyed for the prefix /usr
# (GNUInstallDirs), <prefix>/etc/handeyed otherwise, unless CMAKE_INSTALL_SYSCONFDIR says
# (-DCMAKE_INSTALL_SYSCONFDIR=/etc). The install script works it out again for the prefix it installs to.
set(HANDEYE_CONFIG_DIR ${CMAKE_INSTALL_FULL_SYSCONFDIR}/handeyed)
set(HANDEYE_CONFIG_FILE ${HANDEYE_CONFIG_DIR}/handeyed.toml)
set(HANDEYE_DOC_DIR ${CMAKE_INSTALL_FULL_DATADIR}/handeyed)

# systemd-sysusers and systemd-tmpfiles read only *.conf.
install(FILES handeyed.sysusers DESTINATION ${sysusersdir} RENAME handeyed.conf)
# No tmpfiles.d file: StateDirectory= creates /var/lib/handeyed, owned by the service's user, on start.

# The unit and the default configuration, by a script run at install time (the paths depend on the
# prefix then). The configured directories, as given (relative to the prefix unless absolute):
install(CODE "
  set(handeye_source_dir \"${CMAKE_CURRENT_SOURCE_DIR}\")
  set(handeye_unit_out \"${CMAKE_CURRENT_BINARY_DIR}/installed/handeyed.service\")
  set(handeye_unitdir \"${unitdir}\")
  set(handeye_bindir \"${CMAKE_INSTALL_BINDIR}\")
  set(handeye_sysconfdir \"${CMAKE_INSTALL_SYSCONFDIR}\")
  set(handeye_datadir \"${CMAKE_INSTALL_DATADIR}\")
")
install(CODE [[
  function(handeye_under_prefix var dir)
    if(IS_ABSOLUTE "${dir}")
      set(${var} "${dir}" PARENT_SCOPE)
    else()
      set(${var} "${CMAKE_INSTALL_PREFIX}/${dir}" PARENT_SCOPE)
    endif()
  endfunction()
  handeye_under_prefix(CMAKE_INSTALL_FULL_BINDIR "${handeye_bindir}")
  handeye_under_prefix(handeye_full_unitdir "${handeye_unitdir}")
  handeye_under_prefix(HANDEYE_DOC_DIR "${handeye_datadir}/handeyed")
  # As GNUInstallDirs: the prefix /usr keeps its configuration in /etc, /opt/NAME in /etc/opt/NAME.
  if(CMAKE_INSTALL_PREFIX STREQUAL "/usr" AND NOT IS_ABSOLUTE "${handeye_sysconfdir}")
    set(config_dir "/etc/handeyed")
  elseif(CMAKE_INSTALL_PREFIX MATCHES "^/opt/" AND NOT IS_ABSOLUTE "${handeye_sysconfdir}")
    set(config_dir "/etc${CMAKE_INSTALL_PREFIX}/handeyed")
  else()
    handeye_under_prefix(config_dir "${handeye_sysconfdir}/handeyed")
  endif()
  set(HANDEYE_CONFIG_FILE "${config_dir}/handeyed.toml")

  configure_file("${handeye_source_dir}/handeyed.service.in" "${handeye_unit_out}" @ONLY)
  file(INSTALL DESTINATION "${handeye_full_unitdir}" TYPE FILE FILES "${handeye_unit_out}")

  # The default configuration, unless one is there already: an install never overwrites the
  # integrator's file; the shipped default then goes beside it as handeyed.toml.default.
  set(config_src "${handeye_source_dir}/handeyed.toml")
  if(EXISTS "$ENV{DESTDIR}${HANDEYE_CONFIG_FILE}")
    message(STATUS "Keeping: $ENV{DESTDIR}${HANDEYE_CONFIG_FILE} (the default is handeyed.toml.default)")
    file(INSTALL DESTINATION "${config_dir}" TYPE FILE RENAME handeyed.toml.default FILES "${config_src}")
  else()
    file(INSTALL DESTINATION "${config_dir}" TYPE FILE FILES "${config_src}")
  endif()
]])

# Tests. The shell scripts exit 77 to skip (no systemd-analyze).
find_program(SYSTEMD_ANALYZE systemd-analyze)
set(tests ${CMAKE_CURRENT_SOURCE_DIR}/tests)

# systemd-analyze verify needs ExecStart= to exist: it checks a copy of the unit that names the binary in
# the build tree (the installed copies are checked by systemd_install and systemd_deb).
function(handeye_build_tree_unit)
  set(CMAKE_INSTALL_FULL_BINDIR ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})  # in this function's scope only
  configure_file(handeyed.service.in ${CMAKE_CURRENT_BINARY_DIR}/build-tree/handeyed.service @ONLY)
endfunction()
handeye_build_tree_unit()

add_test(NAME systemd_verify
         COMMAND bash ${tests}/verify.sh "${SYSTEMD_ANALYZE}" ${CMAKE_CURRENT_BINARY_DIR}/build-tree/handeyed.service)
# The exposure score measured for this unit is 1.5 (systemd 252); a change that weakens the sandbox
# noticeably fails this.
add_test(NAME systemd_security
         COMMAND bash ${tests}/security.sh "${SYSTEMD_ANALYZE}" ${CMAKE_CURRENT_BINARY_DIR}/build-tree/handeyed.service 2.0)
add_test(NAME systemd_install
         COMMAND bash ${tests}/install.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install-test
                 ${unitdir} ${sysusersdir} ${HANDEYE_CONFIG_DIR} ${CMAKE_INSTALL_FULL_BINDIR}
                 ${HANDEYE_DOC_DIR} ${CMAKE_INSTALL_PREFIX})
# The Debian package, made by cpack as `--target package` makes it, unpacked into a scratch root: its
# files and modes, the conffile, the maintainer scripts (postinst run on the scratch root), the installed
# unit through systemd-analyze verify, and the installed handeyed --check-config on the installed
# configuration. cpack, like cmake --install, writes the build tree's install_manifest.txt and
# systemd/installed/: the two tests take turns (here, and by flock on BUILD/install_tree.lock with another
# ctest of the same build tree).
add_test(NAME systemd_deb
         COMMAND bash ${tests}/deb.sh ${CMAKE_CPACK_COMMAND} ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/deb-test
                 "${SYSTEMD_ANALYZE}" ${tests}/sensor.yaml)
set_tests_properties(systemd_install systemd_deb PROPERTIES RESOURCE_LOCK install_tree)
# The shipped configuration passes handeyed --check-config once a sensor.yaml is beside it, a misspelt
# key in it is named with file:line, it lists every key the daemon reads with a valid default, and a bad
# chessboard is refused with its line.
foreach(mode default typo every_key chessboard)
  add_test(NAME systemd_config_${mode}
           COMMAND bash ${tests}/config.sh ${mode} $<TARGET_FILE:handeyed> ${CMAKE_CURRENT_SOURCE_DIR}/handeyed.toml
                   ${CMAKE_CURRENT_BINARY_DIR}/config-test-${mode} ${tests}/sensor.yaml
                   "${PROJECT_SOURCE_DIR}/daemon/config.cpp ${PROJECT_SOURCE_DIR}/daemon/devices.cpp")
endforeach()
set_tests_properties(systemd_verify systemd_security systemd_deb PROPERTIES SKIP_RETURN_CODE 77)
