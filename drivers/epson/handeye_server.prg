' handeye pose server for EPSON RC+ 7 (SPEL+).
'
' Serves the sensor PC (handeyed) over TCP/IP port #201, one request per line (the port's terminator:
' CRLF), exactly one reply per request:
'   POSE               -> POSE x y z u v w      flange pose (Tool 0) in the base frame, mm and deg
'   GO x y z u v w     -> OK                    after a joint move to that flange pose, posture kept
'   anything wrong     -> ERR <code> <message>
' One client at a time. When the client goes, the program closes the port and waits for the next one, so
' the sensor PC can reconnect without restarting the program.
' The sensor PC starts it with Remote Ethernet ($Start,0) and stops it with $Stop.
' Installation and the controller settings it needs: INSTALL.md beside this file.

Function main
  String req$, tok$(0)
  Integer n, code

  Tool 0                 ' poses are the flange's: hand-eye calibration is relative to Tool 0
  Speed 20               ' conservative for calibration moves; raise after commissioning
  Accel 20, 20
  Motor On
  OnErr GoTo Failed

WaitClient:
  OpenNet #201 As Server
  WaitNet #201

NextRequest:
  Line Input #201, req$   ' fails when the client has gone: see Failed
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
        ' XY() gives the point default posture flags (Righty, Above, NoFlip, J4Flag 0, J6Flag 0): a move
        ' to it may flip the elbow or wrist, and near U or W = 180 deg turn J6 a full turn. LJM with the
        ' current position as reference picks the flags that move the joints least from here.
        Go LJM(P2, Here)
        Print #201, "OK"
      EndIf
    Default
      Print #201, "ERR 12 unknown request"
  Send
  GoTo NextRequest

Failed:
  code = Err
  ' The client went (Line Input or Print on a port without a connection): wait for the next client.
  If ChkNet(201) < 0 Then
    EResume Reconnect
  EndIf
  ' A request the controller refused (a move out of range, singular, motors off ...): one reply with
  ' RC+'s own code and text, then the next request. Never back into the Select: that would answer twice.
  Print #201, "ERR ", Str$(code), " ", ErrMsg$(code)
  EResume NextRequest

Reconnect:
  CloseNet #201
  GoTo WaitClient
Fend
