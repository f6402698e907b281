# remnant-node: the Linux node (SocketCAN CAN FD + epoll/timerfd/signalfd around the core).

add_executable(remnant-node
  main.c
  options.c
  socketcan.c
  loop.c
  tablefile.c
  keyfile.c
  state.c
  node.c)
target_link_libraries(remnant-node PRIVATE remnant_can remnant_core)
target_compile_options(remnant-node PRIVATE -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)
set_target_properties(remnant-node PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
