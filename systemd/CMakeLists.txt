# The service packaging: the unit, its system user and the default configuration, installed by
# `cmake --install`, and the tests that check them (systemd-analyze verify and security, an install into
# a DESTDIR, the default configuration through handeyed --check-config).
#
# Paths are fixed at configure time (the unit names the binary and the configuration by absolute path):
# choose CMAKE_INSTALL_PREFIX when configuring, and use DESTDIR, not --prefix, to stage an install.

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

# The configuration directory: /etc/handeyed for the prefix /usr (GNUInstallDirs), <prefix>/etc/handeyed
# otherwise, unless CMAKE_INSTALL_SYSCONFDIR says (-DCMAKE_INSTALL_SYSCONFDIR=/etc).
set(HANDEYE_CONFIG_DIR ${CMAKE_INSTALL_FULL_SYSCONFDIR}/handeyed)
set(HANDEYE_CONFIG_FILE ${HANDEYE_CONFIG_DIR}/handeyed.toml)
set(HANDEYE_DOC_DIR ${CMAKE_INSTALL_FULL_DATADIR}/handeyed)

configure_file(handeyed.service.in ${CMAKE_CURRENT_BINARY_DIR}/handeyed.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/handeyed.service DESTINATION ${unitdir})
# systemd-sysusers and systemd-tmpfiles read only *.conf.
install(FILES handeyed.sysusers DESTINATION ${sysusersdir} RENAME handeyed.conf)
# No tmpfiles.d file: StateDirectory= creates /var/lib/handeyed, owned by the service's user, on start.

# The default configuration, unless one is there already: an install never overwrites the integrator's
# file; the shipped default then goes beside it as handeyed.toml.default.
install(CODE "
  set(config_dir \"${HANDEYE_CONFIG_DIR}\")
  set(config_src \"${CMAKE_CURRENT_SOURCE_DIR}/handeyed.toml\")
  if(EXISTS \"\$ENV{DESTDIR}\${config_dir}/handeyed.toml\")
    message(STATUS \"Keeping: \$ENV{DESTDIR}\${config_dir}/handeyed.toml (the default is handeyed.toml.default)\")
    file(INSTALL DESTINATION \"\${config_dir}\" TYPE FILE RENAME handeyed.toml.default FILES \"\${config_src}\")
  else()
    file(INSTALL DESTINATION \"\${config_dir}\" TYPE FILE FILES \"\${config_src}\")
  endif()
")

# Tests. The shell scripts exit 77 to skip (no systemd-analyze).
find_program(SYSTEMD_ANALYZE systemd-analyze)
set(tests ${CMAKE_CURRENT_SOURCE_DIR}/tests)

# systemd-analyze verify needs ExecStart= to exist: it checks a copy of the unit that names the binary in
# the build tree (the installed copy is checked by systemd_install).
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
         COMMAND bash ${tests}/security.sh "${SYSTEMD_ANALYZE}" ${CMAKE_CURRENT_BINARY_DIR}/handeyed.service 2.0)
add_test(NAME systemd_install
         COMMAND bash ${tests}/install.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install-test
                 ${unitdir} ${sysusersdir} ${HANDEYE_CONFIG_DIR} ${CMAKE_INSTALL_FULL_BINDIR}
                 ${HANDEYE_DOC_DIR} ${CMAKE_INSTALL_PREFIX})
# The shipped configuration passes handeyed --check-config once a sensor.yaml is beside it, a misspelt
# key in it is named with file:line, it lists every key the daemon reads with a valid default, and a bad
# chessboard is refused with its line.
foreach(mode default typo every_key chessboard)
  add_test(NAME systemd_config_${mode}
           COMMAND bash ${tests}/config.sh ${mode} $<TARGET_FILE:handeyed> ${CMAKE_CURRENT_SOURCE_DIR}/handeyed.toml
                   ${CMAKE_CURRENT_BINARY_DIR}/config-test-${mode} "${PROJECT_SOURCE_DIR}/daemon/config.cpp ${PROJECT_SOURCE_DIR}/daemon/devices.cpp")
endforeach()
set_tests_properties(systemd_verify systemd_security PROPERTIES SKIP_RETURN_CODE 77)
