' handeye pose server for EPSON RC+ 7 (SPEL+).
'
' Serves the sensor PC (handeyed) over TCP/IP port #201, one request per line (the port's terminator:
' CRLF), exactly one reply per request:
'   POSE               -> POSE x y z u v w j1 j2 j3 j4 j5 j6
'                         flange pose (Tool 0) in the base frame, mm and deg, then the six joint angles
'                         in deg, all of one instant, 4 decimals (the joints: for robot calibration)
'   GO x y z u v w     -> OK                    after a joint move to that flange pose, posture kept
'   GO not six numbers -> ERR 12 GO needs six numbers    (and no move)
'   anything wrong     -> ERR <code> <message>
' One client at a time. When the client goes, the program closes the port and waits for the next one, so
' the sensor PC can reconnect without restarting the program.
' The sensor PC starts it with Remote Ethernet ($Start,0) and stops it with $Stop.
' Installation and the controller settings it needs: INSTALL.md beside this file.
'
' Points: the program uses only HE_POSE and HE_TARGET, in the range P990-P999 that INSTALL.md reserves
' for it; it never writes the cell's own points. Change the two numbers here if the cell uses them.
#define HE_POSE P990
#define HE_TARGET P991

Function main
  String req$, tok$(0), reply$
  Integer n, code, i
  Boolean wellFormed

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
      HE_POSE = RealPos   ' once: the six coordinates and the six joints of one instant
      reply$ = "POSE " + FmtStr$(CX(HE_POSE), "0.0000") + " " + FmtStr$(CY(HE_POSE), "0.0000") + " " + FmtStr$(CZ(HE_POSE), "0.0000") + " " + FmtStr$(CU(HE_POSE), "0.0000") + " " + FmtStr$(CV(HE_POSE), "0.0000") + " " + FmtStr$(CW(HE_POSE), "0.0000")
      ' The joints of that same point (its posture flags included): the angles the controller's model
      ' maps to the pose above, not a second reading of the arm a moment later, as Agl(i) would be.
      For i = 1 To 6
        reply$ = reply$ + " " + FmtStr$(PAgl(HE_POSE, i), "0.0000")
      Next i
      Print #201, reply$   ' at most 12 fields of about 10 characters: within a string's 255
    Case "GO"
      ' Val() of a malformed number is 0 (or what it read before the bad character): a garbled field
      ' would send the arm towards coordinate 0. Every field is checked before anything moves.
      wellFormed = False
      If n = 7 Then
        wellFormed = True
        For i = 1 To 6
          If HeIsNumber(tok$(i)) = False Then wellFormed = False
        Next i
      EndIf
      If wellFormed = False Then
        Print #201, "ERR 12 GO needs six numbers"
      Else
        HE_TARGET = XY(Val(tok$(1)), Val(tok$(2)), Val(tok$(3)), Val(tok$(4)), Val(tok$(5)), Val(tok$(6)))
        ' XY() gives the point default posture flags (Righty, Above, NoFlip, J4Flag 0, J6Flag 0): a move
        ' to it may flip the elbow or wrist, and near U or W = 180 deg turn J6 a full turn. LJM with the
        ' current position as reference picks the flags that move the joints least from here.
        Go LJM(HE_TARGET, Here)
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

' A number as the sensor PC writes it: an optional leading "-", then digits with at most one "." and at
' least one digit ("12", "-0.5", ".5", "450."). Anything else (a letter, "nan", an exponent, a second
' sign or point, an empty field) is no number, and Val() would read it as 0. Checked by character codes:
' 45 "-", 46 ".", 48-57 "0"-"9".
Function HeIsNumber(s$ As String) As Boolean
  Integer i, c, digits, dots
  HeIsNumber = False
  digits = 0
  dots = 0
  For i = 1 To Len(s$)
    c = Asc(Mid$(s$, i, 1))
    If c >= 48 And c <= 57 Then
      digits = digits + 1
    ElseIf c = 46 Then
      dots = dots + 1
    ElseIf c <> 45 Or i <> 1 Then
      Exit Function
    EndIf
  Next i
  If digits > 0 And dots <= 1 Then HeIsNumber = True
Fend
