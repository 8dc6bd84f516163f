' handeye pose server for EPSON RC+ 7 (SPEL+).
'
' Serves the sensor PC (handeyed) over TCP/IP port #201, one request per line, CRLF:
'   POSE               -> POSE x y z u v w      flange pose (Tool 0) in the base frame, mm and deg
'   GO x y z u v w     -> OK                    after a joint-interpolated move to that flange pose
'   anything wrong     -> ERR <code> <message>
' The sensor PC starts it with Remote Ethernet ($Start,0) and stops it with $Stop.
' Installation and the controller settings it needs: INSTALL.md beside this file.

Function main
  String req$, tok$(0)
  Integer n
  OnErr GoTo Failed

  Tool 0                 ' poses are the flange's: hand-eye calibration is relative to Tool 0
  Speed 20               ' conservative for calibration moves; raise after commissioning
  Accel 20, 20
  Motor On

  OpenNet #201 As Server
  WaitNet #201
  Do
    Line Input #201, req$
    n = ParseStr(RTrim$(req$), tok$(), " ")
    Select UCase$(tok$(0))
      Case "POSE"
        P1 = RealPos
        Print #201, "POSE ", FmtStr$(CX(P1), "0.0000"), " ", FmtStr$(CY(P1), "0.0000"), " ", FmtStr$(CZ(P1), "0.0000"), " ", FmtStr$(CU(P1), "0.0000"), " ", FmtStr$(CV(P1), "0.0000"), " ", FmtStr$(CW(P1), "0.0000")
      Case "GO"
        If n <> 7 Then
          Print #201, "ERR 12 GO needs six numbers"
        Else
          P2 = XY(Val(tok$(1)), Val(tok$(2)), Val(tok$(3)), Val(tok$(4)), Val(tok$(5)), Val(tok$(6)))
          Go P2
          Print #201, "OK"
        EndIf
      Default
        Print #201, "ERR 12 unknown request"
    Send
  Loop
  Exit Function

Failed:
  ' A move that cannot be made (out of range, singular, collision, motors off) answers ERR with the
  ' controller's own code and text; the program keeps serving.
  Print #201, "ERR ", Str$(Err), " ", ErrMsg$(Err)
  EResume Next
Fend
